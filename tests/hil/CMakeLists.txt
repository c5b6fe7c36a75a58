# hil: the two CAN programs (ffdrive-fw, ffdrive-plant) over SocketCAN vcan — inside User-Mode
# Linux when the kernel has no CAN (spec §8, scripts/hil-run.sh). Each test boots its own UML;
# they share one lock so that the real-time run has the machine to itself. Exit 77 = skipped
# (no vcan and no UML). Not in sanitizer trees: ASan's shadow mappings and the real-time run
# do not belong inside UML.
if(FFDRIVE_SANITIZE)
  return()
endif()

foreach(scenario lockstep client realtime ifdown)
  set(name ${FFDRIVE_TEST_PREFIX}hil.can_${scenario})
  add_test(NAME ${name}
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/hil_test.sh ${scenario}
                   $<TARGET_FILE_DIR:ffdrive-fw> ${CMAKE_CURRENT_BINARY_DIR}/${scenario})
  set_tests_properties(${name} PROPERTIES LABELS hil TIMEOUT 300 SKIP_RETURN_CODE 77
                                          RESOURCE_LOCK ffdrive_hil_uml)
endforeach()
