# hil: the two CAN programs (ffdrive-fw, ffdrive-plant) over SocketCAN vcan — inside User-Mode
# Linux when the kernel has no CAN (spec §8, scripts/hil-run.sh). Each test boots its own UML;
# they share one lock so that the real-time run has the machine to itself. Exit 77 = skipped
# (no vcan and no UML). Not in sanitizer trees: ASan's shadow mappings and the real-time run
# do not belong inside UML.
if(FFDRIVE_SANITIZE)
  return()
endif()

foreach(scenario lockstep client realtime ifdown ident errframes)
  set(name ${FFDRIVE_TEST_PREFIX}hil.can_${scenario})
  add_test(NAME ${name}
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/hil_test.sh ${scenario}
                   $<TARGET_FILE_DIR:ffdrive-fw> ${CMAKE_CURRENT_BINARY_DIR}/${scenario})
  set_tests_properties(${name} PROPERTIES LABELS hil TIMEOUT 300 SKIP_RETURN_CODE 77
                                          RESOURCE_LOCK ffdrive_hil_uml)
endforeach()

# Fault injection over vcan (docs/reliability.md): the real-time scenario with ffdrive-canfault
# between the firmware (vcan0) and the plant (vcan1): 5 % of the plant's frames lost, 2-frame
# bursts every 500, 1 in 10 delayed 3 ms, 2 % duplicated. fault_bin/ holds the programs, with
# fault_plant.sh standing in for ffdrive-plant.
set(_fault_bin ${CMAKE_CURRENT_BINARY_DIR}/fault_bin)
file(MAKE_DIRECTORY ${_fault_bin})
file(WRITE ${_fault_bin}/canfault.args
     "--loss 0.05 --burst-every 500 --burst-len 2 --delay-ms 3 --delay-p 0.1 --dup 0.02 --seed 7\n")
add_custom_target(
  hil_fault_bin ALL
  COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:ffdrive-fw> ${_fault_bin}/ffdrive-fw
  COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:ffdrive-plant>
          ${_fault_bin}/ffdrive-plant.real
  COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:ffdrive-canfault>
          ${_fault_bin}/ffdrive-canfault
  COMMAND ${CMAKE_COMMAND} -E create_symlink ${CMAKE_CURRENT_SOURCE_DIR}/fault_plant.sh
          ${_fault_bin}/ffdrive-plant
  DEPENDS ffdrive-fw ffdrive-plant ffdrive-canfault
  VERBATIM)
add_test(NAME ${FFDRIVE_TEST_PREFIX}hil.can_fault
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/fault_hil.sh ${_fault_bin}
                 ${CMAKE_CURRENT_BINARY_DIR}/fault)
set_tests_properties(${FFDRIVE_TEST_PREFIX}hil.can_fault PROPERTIES LABELS hil TIMEOUT 300
                     SKIP_RETURN_CODE 77 RESOURCE_LOCK ffdrive_hil_uml)
