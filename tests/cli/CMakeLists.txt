# The host programs' command lines (tests/cli/cli_test.sh): help, version, errors, --opt=value and
# inputs checked before outputs (label unit, seconds), and the reproduction of a run from the
# command its report.md records (label sim, three short runs and a rerun).
foreach(case help version errors opt_equals inputs_first)
  set(name ${FFDRIVE_TEST_PREFIX}unit.cli_${case})
  add_test(NAME ${name}
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh ${case}
                   $<TARGET_FILE_DIR:ffdrive-sim> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/${case})
  set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 300)
endforeach()

if(NOT FFDRIVE_SANITIZE)
  add_test(NAME sim.cli_report_reproduces
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh reproduces
                   $<TARGET_FILE_DIR:ffdrive-sim> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/reproduces)
  set_tests_properties(sim.cli_report_reproduces PROPERTIES LABELS sim TIMEOUT 900)
  add_test(NAME sim.cli_payload
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh payload
                   $<TARGET_FILE_DIR:ffdrive-sim> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/payload)
  set_tests_properties(sim.cli_payload PROPERTIES LABELS sim TIMEOUT 900)
endif()
