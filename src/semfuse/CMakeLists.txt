# One library per module. The allowed dependencies between them are written once, in
# scripts/check-layering.py (run by `make test`), and drawn in docs/architecture.md:
# core <- data <- {perception, fusion, map, sim, io} ; {core, data, io} <- eval ;
# {core, data, io, stage config headers} <- config ; everything <- pipeline <- viewer <- apps.
add_subdirectory(core)
add_subdirectory(data)
add_subdirectory(perception)
add_subdirectory(fusion)
add_subdirectory(map)
add_subdirectory(sim)
add_subdirectory(io)
add_subdirectory(eval)
add_subdirectory(config)
add_subdirectory(pipeline)
add_subdirectory(viewer)
