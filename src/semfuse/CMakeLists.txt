# Dependencies flow downward only (DESIGN.md):
# core <- perception, fusion, map, sim <- io, eval <- pipeline <- apps / ros / web.
add_subdirectory(core)
add_subdirectory(perception)
add_subdirectory(fusion)
add_subdirectory(map)
add_subdirectory(sim)
add_subdirectory(io)
add_subdirectory(eval)
add_subdirectory(pipeline)
