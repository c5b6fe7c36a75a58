# hil: the two CAN programs (ffdrive-fw, ffdrive-plant) over SocketCAN vcan — inside User-Mode
# Linux when the kernel has no CAN (scripts/hil-run.sh, docs/hil.md). Each test boots its own UML;
# they share one lock so that the real-time run has the machine to itself. Exit 77 = skipped
# (no vcan and no UML). TIMEOUT 900 s lies above the runner's 600 s cap on UML, so a stuck run
# ends in the runner with its log (beside builds at load 10, hil.can_ident took over 300 s).
# Not in sanitizer trees: ASan's shadow mappings and the real-time run
# do not belong inside UML.
if(FFDRIVE_SANITIZE)
  return()
endif()

foreach(scenario lockstep client realtime ifdown ident errframes pause stuck blocked)
  set(name ${FFDRIVE_TEST_PREFIX}hil.can_${scenario})
  add_test(NAME ${name}
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/hil_test.sh ${scenario}
                   $<TARGET_FILE_DIR:ffdrive-fw> ${CMAKE_CURRENT_BINARY_DIR}/${scenario})
  set_tests_properties(${name} PROPERTIES LABELS hil TIMEOUT 900 SKIP_RETURN_CODE 77
                                          RESOURCE_LOCK ffdrive_hil_uml)
endforeach()

# The product image in the loop (docs/hil.md, "The image in the loop"): the cross trees'
# ffdrive_fw under QEMU inside UML, its UART bridged to vcan0, ffdrive-plant the drive,
# image_client.py the client. The images come from the m4f and m3 trees (make test builds every
# tree before it runs the tests); a missing image fails the test. -icount shift 3 models 125 M
# instructions/s (below an M4F at 168 MHz), shift 4 62.5 M/s (below an M3 at 72 MHz).
# The host float controller on an image run's own inputs (check_hil.py compares the torques).
add_executable(image_replay image_replay.cpp)
target_link_libraries(image_replay PRIVATE ffdrive_cli)
ffdrive_strict_warnings(image_replay)
set(FFDRIVE_IMAGE_DIR ${PROJECT_SOURCE_DIR}/build CACHE PATH
    "where the cross trees are (their ffdrive_fw images run in the hil image tests)")
foreach(cfg "m4f;mps2-an386;3" "m3;mps2-an385;4")
  list(GET cfg 0 variant)
  list(GET cfg 1 machine)
  list(GET cfg 2 shift)
  set(name ${FFDRIVE_TEST_PREFIX}hil.image_${variant})
  add_test(NAME ${name}
           COMMAND env HIL_IMAGE=${FFDRIVE_IMAGE_DIR}/${variant}/firmware/target/ffdrive_fw.elf
                   IMAGE_REPLAY=$<TARGET_FILE:image_replay>
                   HIL_QEMU_MACHINE=${machine} HIL_ICOUNT=${shift}
                   sh ${CMAKE_CURRENT_SOURCE_DIR}/hil_test.sh image $<TARGET_FILE_DIR:ffdrive-fw>
                   ${CMAKE_CURRENT_BINARY_DIR}/image_${variant})
  set_tests_properties(${name} PROPERTIES LABELS hil TIMEOUT 900 SKIP_RETURN_CODE 77
                                          RESOURCE_LOCK ffdrive_hil_uml)
endforeach()

# Fault injection over vcan (docs/reliability.md): the real-time scenario with ffdrive-canfault
# between the firmware (vcan0) and the plant (vcan1), faults on the plant's frames. One test per
# setting, a sweep over loss, bursts, delay, duplicates and reordering:
#   fault          5 % lost, 2-frame bursts every 500, 1 in 10 delayed 3 ms, 2 % duplicated
#   fault_loss20   20 % lost
#   fault_burst50  50-frame bursts every 3000 (longer than the watchdog: it must latch)
#   fault_late5    30 % delayed 5 ms, 10 % reordered, 5 % duplicated
# Each gets its own folder of links (fault_bin_<name>/: the programs, fault_plant.sh standing in
# for ffdrive-plant, canfault.args) and names the injector counters that must be > 0.
function(ffdrive_hil_fault name args counters)
  set(bin ${CMAKE_CURRENT_BINARY_DIR}/fault_bin_${name})
  file(MAKE_DIRECTORY ${bin})
  file(WRITE ${bin}/canfault.args "${args}\n")
  add_custom_target(
    hil_fault_bin_${name} ALL
    COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:ffdrive-fw> ${bin}/ffdrive-fw
    COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:ffdrive-plant>
            ${bin}/ffdrive-plant.real
    COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:ffdrive-canfault>
            ${bin}/ffdrive-canfault
    COMMAND ${CMAKE_COMMAND} -E create_symlink ${CMAKE_CURRENT_SOURCE_DIR}/fault_plant.sh
            ${bin}/ffdrive-plant
    DEPENDS ffdrive-fw ffdrive-plant ffdrive-canfault
    VERBATIM)
  set(test ${FFDRIVE_TEST_PREFIX}hil.can_${name})
  add_test(NAME ${test} COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/fault_hil.sh ${bin}
                                ${CMAKE_CURRENT_BINARY_DIR}/${name} ${counters})
  set_tests_properties(${test} PROPERTIES LABELS hil TIMEOUT 900 SKIP_RETURN_CODE 77
                                          RESOURCE_LOCK ffdrive_hil_uml)
endfunction()

ffdrive_hil_fault(
  fault "--loss 0.05 --burst-every 500 --burst-len 2 --delay-ms 3 --delay-p 0.1 --dup 0.02 --seed 7"
  "lost burst_lost delayed duplicated forwarded_plant_to_fw")
ffdrive_hil_fault(fault_loss20 "--loss 0.2 --seed 8" "lost forwarded_plant_to_fw")
ffdrive_hil_fault(fault_burst50 "--burst-every 3000 --burst-len 50 --seed 9"
                  "burst_lost forwarded_plant_to_fw")
ffdrive_hil_fault(fault_late5 "--delay-ms 5 --delay-p 0.3 --reorder 0.1 --dup 0.05 --seed 10"
                  "delayed reordered duplicated forwarded_plant_to_fw")
