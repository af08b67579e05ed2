# SemanticKITTI's 20 learning classes (semantic-kitti.yaml learning_map_inv order: what RangeNet++,
# SalsaNext and 3D-MiniNet output) -> uav15 taxonomy. Same correspondence as
# io::load_semantickitti_mapping() uses for the ground-truth labels.
name: semantickitti20
native_classes: [unlabeled, car, bicycle, motorcycle, truck, other-vehicle, person, bicyclist,
                 motorcyclist, road, parking, sidewalk, other-ground, building, fence,
                 vegetation, trunk, terrain, pole, traffic-sign]
mapping:
  unlabeled: unlabeled     # never a training target (ignored by the loss)
  car: car
  bicycle: bicycle
  motorcycle: bicycle      # two-wheelers
  truck: truck
  other-vehicle: truck     # buses, trams, trailers (uav15 merges trucks and buses)
  person: person
  bicyclist: person        # the rider, as Cityscapes' rider
  motorcyclist: person
  road: road
  parking: road
  sidewalk: sidewalk
  other-ground: terrain
  building: building
  fence: barrier
  vegetation: vegetation
  trunk: vegetation
  terrain: terrain
  pole: pole
  traffic-sign: traffic-sign
