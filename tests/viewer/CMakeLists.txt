# The viewer (ctest -L web): the library without HTTP always; with the HTTP front-end (cpp-httplib
# found) the server tests and the browser tests with headless Chromium, which skip with a message
# when Chromium is not installed.
semfuse_test(test_viewer SOURCES test_viewer.cpp LABEL web
  DEPS semfuse::viewer semfuse::io semfuse::map semfuse::core)
if(SEMFUSE_HAVE_VIEWER)
  semfuse_test(test_viewer_server SOURCES test_viewer_server.cpp LABEL web
    DEPS semfuse::web semfuse::viewer semfuse::io semfuse::core)
  foreach(case usage not_a_run token_off_loopback view_seconds run_view)
    add_test(NAME cli_view_${case}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_view.sh $<TARGET_FILE:semfuse> ${case}
              ${CMAKE_CURRENT_BINARY_DIR}/cli)
    set_tests_properties(cli_view_${case} PROPERTIES LABELS web TIMEOUT 120)
  endforeach()
  foreach(case demo_live view_data)
    add_test(NAME browser_${case}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.sh $<TARGET_FILE:semfuse> ${case}
              ${CMAKE_CURRENT_BINARY_DIR}/browser)
    set_tests_properties(browser_${case} PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 600
      RESOURCE_LOCK viewer_browser)
  endforeach()
endif()
