# COCO 80 detection classes (Darknet coco.names spelling, e.g. 'motorbike') -> uav15 taxonomy.
# Only the classes that detection fusion uses are mapped (paper: person, vehicle, bicycle);
# every other COCO class is dropped (null), so its boxes never reach fusion.
name: coco80
native_classes: [person, bicycle, car, motorbike, aeroplane, bus, train, truck, boat, "traffic light", "fire hydrant", "stop sign", "parking meter", bench, bird, cat, dog, horse, sheep, cow, elephant, bear, zebra, giraffe, backpack, umbrella, handbag, tie, suitcase, frisbee, skis, snowboard, "sports ball", kite, "baseball bat", "baseball glove", skateboard, surfboard, "tennis racket", bottle, "wine glass", cup, fork, knife, spoon, bowl, banana, apple, sandwich, orange, broccoli, carrot, "hot dog", pizza, donut, cake, chair, sofa, pottedplant, bed, diningtable, toilet, tvmonitor, laptop, mouse, remote, keyboard, "cell phone", microwave, oven, toaster, sink, refrigerator, book, clock, vase, scissors, "teddy bear", "hair drier", toothbrush]
mapping:
  person: person
  bicycle: bicycle
  car: car
  motorbike: bicycle   # two-wheelers
  aeroplane: null
  bus: truck   # uav15 merges trucks and buses
  train: null
  truck: truck
  boat: null
  "traffic light": null
  "fire hydrant": null
  "stop sign": null
  "parking meter": null
  bench: null
  bird: null
  cat: null
  dog: null
  horse: null
  sheep: null
  cow: null
  elephant: null
  bear: null
  zebra: null
  giraffe: null
  backpack: null
  umbrella: null
  handbag: null
  tie: null
  suitcase: null
  frisbee: null
  skis: null
  snowboard: null
  "sports ball": null
  kite: null
  "baseball bat": null
  "baseball glove": null
  skateboard: null
  surfboard: null
  "tennis racket": null
  bottle: null
  "wine glass": null
  cup: null
  fork: null
  knife: null
  spoon: null
  bowl: null
  banana: null
  apple: null
  sandwich: null
  orange: null
  broccoli: null
  carrot: null
  "hot dog": null
  pizza: null
  donut: null
  cake: null
  chair: null
  sofa: null
  pottedplant: null
  bed: null
  diningtable: null
  toilet: null
  tvmonitor: null
  laptop: null
  mouse: null
  remote: null
  keyboard: null
  "cell phone": null
  microwave: null
  oven: null
  toaster: null
  sink: null
  refrigerator: null
  book: null
  clock: null
  vase: null
  scissors: null
  "teddy bear": null
  "hair drier": null
  toothbrush: null
