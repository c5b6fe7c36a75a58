#pragma once
// A small decoder of candump logs (`candump -l`, `candump -L`): every frame of the protocol by
// name and field, through the core's codec (docs/protocol.md); refused frames say why.
//
//   (1700000000.000123) vcan0 181##1000001000502...   ->
//   1700000000.000123 vcan0 0x181 drive feedback seq=16 sync=1 statusword=0x0237 ...

#include <cstdio>
#include <string>

#include "ffdrive/can/protocol.hpp"

namespace ffdrive::sim {

// One candump log line -> time, interface and frame; false if the line is not a frame.
bool parse_candump_line(const std::string& line, double& time_s, std::string& ifname,
                        can::Frame& frame);
// "drive feedback seq=16 sync=1 ..." or "REFUSED (wrong length) id 0x181 len 8".
std::string describe_frame(const can::Frame& frame);
// Decodes a whole file to `out`; a line that is not a candump frame is an error.
bool decode_candump_file(const std::string& path, std::FILE* out, std::string& error);

}  // namespace ffdrive::sim
