# Cityscapes' 19 training classes plus the ignore / background output that ESPNet was trained with
# (index 19: everything Cityscapes marks "void") -> uav15 taxonomy.
name: cityscapes19-background
native_classes: [road, sidewalk, building, wall, fence, pole, traffic light, traffic sign,
                 vegetation, terrain, sky, person, rider, car, truck, bus, train, motorcycle, bicycle,
                 background]
mapping:   # as configs/mappings/cityscapes19.yaml, plus the background output
  road: road
  sidewalk: sidewalk
  building: building
  wall: building
  fence: barrier
  pole: pole
  traffic light: traffic-sign
  traffic sign: traffic-sign
  vegetation: vegetation
  terrain: terrain
  sky: sky
  person: person
  rider: person
  car: car
  truck: truck
  bus: truck
  train: truck
  motorcycle: bicycle
  bicycle: bicycle
  background: unlabeled
