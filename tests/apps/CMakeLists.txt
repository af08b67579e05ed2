# CLI tests (ctest -L cli): the `semfuse` binary run as a user would, one case each.
set(cli_cases help help_commands unknown_command bad_usage runtime_failure sim_writes_sequence
  run_on_sequence demo_outputs detect_outputs eval_kitti taxonomy bench_outputs demo_networks
  import_nuscenes run_nuscenes own_data_doc map_info_export_query export_bag_without_ros
  out_folder input_messages)
foreach(case ${cli_cases})
  add_test(NAME cli_${case}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_tests.sh $<TARGET_FILE:semfuse> ${case}
            ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(cli_${case} PROPERTIES LABELS cli SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()
# Fault suite (ctest -L faults): a simulated sequence damaged one way per case; the run must not
# abort, must name the file and field in one line, count what it skipped, and exit 1 only when
# nothing usable was left.
foreach(case truncated_scan nan_points missing_camera_files time_backwards nothing_usable
    camera_silent_5s thermal_never_starts duplicate_stamps config_fields truncated_weights
    lidar_stats_empty)
  add_test(NAME faults_${case}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/faults_tests.sh $<TARGET_FILE:semfuse> ${case}
            ${CMAKE_CURRENT_BINARY_DIR}/faults)
  set_tests_properties(faults_${case} PROPERTIES LABELS faults TIMEOUT 300)
endforeach()
# The soak's machinery (scripts/soak.sh --short: 6 s of a looped recording in real time, monitored).
add_test(NAME soak_short
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/soak_short_test.sh $<TARGET_FILE:semfuse>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/soak_short)
set_tests_properties(soak_short PROPERTIES LABELS "cli;soak" TIMEOUT 300)
# kill -9 at random points of map saves and runs (52 trials): outputs stay complete or absent.
add_test(NAME faults_kill9
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill9_test.sh $<TARGET_FILE:semfuse>
          $<TARGET_FILE:map_save_loop> ${CMAKE_CURRENT_BINARY_DIR}/kill9)
set_tests_properties(faults_kill9 PROPERTIES LABELS faults TIMEOUT 300)
