# nuScenes v1.0 annotation categories (category.json, the devkit's 23 classes) -> uav15 taxonomy.
# Used by `semfuse import nuscenes` (every category of the imported annotations must be listed:
# an unknown one is an error) and by `semfuse eval --nuscenes` (boxes mapped to car and person
# give the in-box figures; every box, mapped or not, counts for "near a box").
# Pedestrians are the four classes of nuScenes' detection "pedestrian"; wheelchairs, strollers
# and personal mobility devices are not (null: no in-box figure, still a box).
name: nuscenes
native_classes: [human.pedestrian.adult, human.pedestrian.child, human.pedestrian.wheelchair, human.pedestrian.stroller, human.pedestrian.personal_mobility, human.pedestrian.police_officer, human.pedestrian.construction_worker, animal, vehicle.car, vehicle.motorcycle, vehicle.bicycle, vehicle.bus.bendy, vehicle.bus.rigid, vehicle.truck, vehicle.construction, vehicle.emergency.ambulance, vehicle.emergency.police, vehicle.trailer, movable_object.barrier, movable_object.trafficcone, movable_object.pushable_pullable, movable_object.debris, static_object.bicycle_rack]
mapping:
  human.pedestrian.adult: person
  human.pedestrian.child: person
  human.pedestrian.wheelchair: null
  human.pedestrian.stroller: null
  human.pedestrian.personal_mobility: null
  human.pedestrian.police_officer: person
  human.pedestrian.construction_worker: person
  animal: null
  vehicle.car: car
  vehicle.motorcycle: bicycle          # two-wheelers, as coco80.yaml
  vehicle.bicycle: bicycle
  vehicle.bus.bendy: truck             # uav15 merges trucks and buses
  vehicle.bus.rigid: truck
  vehicle.truck: truck
  vehicle.construction: truck
  vehicle.emergency.ambulance: truck
  vehicle.emergency.police: car
  vehicle.trailer: truck
  movable_object.barrier: barrier
  movable_object.trafficcone: object
  movable_object.pushable_pullable: object
  movable_object.debris: object
  static_object.bicycle_rack: object
