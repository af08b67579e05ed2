# Cityscapes 19 training classes (ENet, DeepLab, ... trained on Cityscapes) -> uav15 taxonomy.
name: cityscapes19
native_classes: [road, sidewalk, building, wall, fence, pole, traffic light, traffic sign,
                 vegetation, terrain, sky, person, rider, car, truck, bus, train, motorcycle, bicycle]
mapping:
  road: road
  sidewalk: sidewalk
  building: building
  wall: building        # walls are built structure
  fence: barrier
  pole: pole
  traffic light: traffic-sign   # both are small pole-mounted signals
  traffic sign: traffic-sign
  vegetation: vegetation
  terrain: terrain
  sky: sky
  person: person
  rider: person         # the person riding; the bicycle itself is a separate class
  car: car
  truck: truck
  bus: truck            # uav15 merges trucks and buses
  train: truck
  motorcycle: bicycle   # two-wheelers
  bicycle: bicycle
