#pragma once
// The bus budgets of docs/protocol.md: the chosen mapping (one six-axis drive device, CAN FD)
// and the alternatives it was chosen over. `ffdrive-fw --bus-load` prints the table from these.

#include <array>

#include "ffdrive/can/bus_load.hpp"
#include "ffdrive/can/protocol.hpp"

namespace ffdrive::can {

inline constexpr BitTiming kClassic1M{1e-6, 1e-6};
inline constexpr BitTiming kFd1M5M{1e-6, 0.2e-6};

// The protocol as built: SYNC, the drive's feedback TPDO and its command RPDO every tick,
// firmware status at 100 Hz, two heartbeats at 10 Hz (commands/EMCY are sporadic).
inline constexpr std::array<LoadItem, 5> kChosenMapping{{
    {"SYNC 0x080", kSyncLen, false, 1000.0},
    {"drive feedback 0x181", kDriveFeedbackLen, true, 1000.0},
    {"drive command 0x201", kDriveCommandLen, true, 1000.0},
    {"firmware status 0x190", kFwStatusLen, true, 100.0},
    {"heartbeats 0x701, 0x710", kHeartbeatLen, false, 20.0},
}};

// Identification runs: the same plus the drive's torque-actual TPDO2 every tick.
inline constexpr std::array<LoadItem, 6> kIdentificationMapping{{
    {"SYNC 0x080", kSyncLen, false, 1000.0},
    {"drive feedback 0x181", kDriveFeedbackLen, true, 1000.0},
    {"drive torque actual 0x281", kDriveTorqueLen, true, 1000.0},
    {"drive command 0x201", kDriveCommandLen, true, 1000.0},
    {"firmware status 0x190", kFwStatusLen, true, 100.0},
    {"heartbeats 0x701, 0x710", kHeartbeatLen, false, 20.0},
}};

// The same information per axis as six classic-CAN drives (CiA 402 single-axis, 8-byte PDOs:
// position int32 + statusword + seq; target torque int16 + offset int16 + controlword + seq).
inline constexpr std::array<LoadItem, 3> kPerAxisClassic{{
    {"SYNC", 1, false, 1000.0},
    {"6 x TPDO position (8 B)", 8, false, 6000.0},
    {"6 x RPDO torque + offset (8 B)", 8, false, 6000.0},
}};

// Six single-axis drives on CAN FD (8-byte TPDOs, 12-byte RPDOs with int32 torques).
inline constexpr std::array<LoadItem, 3> kPerAxisFd{{
    {"SYNC", 1, false, 1000.0},
    {"6 x TPDO position (8 B FD)", 8, true, 6000.0},
    {"6 x RPDO torque + offset (12 B FD)", 12, true, 6000.0},
}};

// The smallest per-axis mapping, classic CAN: SYNC + six 4-byte positions + six 2-byte torques.
// About 90 % of a 1 Mbit/s bus before stuffing, over 100 % in the worst case (docs/protocol.md).
inline constexpr std::array<LoadItem, 3> kMinimalClassic{{
    {"SYNC", 0, false, 1000.0},
    {"6 x position (4 B)", 4, false, 6000.0},
    {"6 x torque (2 B)", 2, false, 6000.0},
}};

}  // namespace ffdrive::can
