#pragma once
// Worst-case frame times and bus load (11-bit identifiers), for the protocol's bus budget
// (docs/protocol.md, bus-load table). Integer bit counts per phase; seconds only at the end.
//
// Classic CAN (ISO 11898-1, Davis et al. 2007): 34 + 8n stuffable bits (SOF..CRC), worst case
// one stuff bit per 4 after the first, plus 13 fixed bits (CRC delimiter, ACK, EOF, 3 bits of
// intermission): bits = 8n + 47 + floor((34 + 8n − 1)/4). 8 bytes: 135 bits.
//
// CAN FD (ISO 11898-1:2015) with bit-rate switch:
//   arbitration phase, nominal rate: SOF, 11-bit id, RRS, IDE, FDF, res, BRS = 17 bits, with
//     its worst-case dynamic stuff bits floor((17 − 1)/4) = 4;
//   data phase, data rate: ESI + DLC = 5 bits + 8n data bits, the remaining dynamic stuff bits
//     of the whole SOF..data run, floor((17 + 5 + 8n − 1)/4) − 4, then the stuff count (4) and
//     CRC (17 bits for n ≤ 16, 21 above) with their fixed stuff bits (one before the stuff
//     count and one after every 4 bits: 6 resp. 7);
//   back at nominal rate (counted there, conservatively): CRC delimiter, ACK slot, ACK
//     delimiter, 7 EOF, 3 intermission = 13 bits.
// Without bit-rate switch the data phase runs at the nominal rate.

#include <cstddef>
#include <cstdint>

namespace ffdrive::can {

struct BitTiming {
  double nominal_bit_s = 1e-6;  // arbitration bit rate 1 Mbit/s
  double data_bit_s = 1e-6;     // CAN FD data-phase bit rate (5 Mbit/s: 0.2e-6)
};

struct FrameBits {
  std::uint32_t nominal = 0;  // bits at the nominal rate
  std::uint32_t data = 0;     // bits at the data rate (0 for classic frames)
};

constexpr bool valid_fd_length(std::uint32_t n) {
  return n <= 8 || n == 12 || n == 16 || n == 20 || n == 24 || n == 32 || n == 48 || n == 64;
}

constexpr FrameBits classic_frame_bits(std::uint32_t n) {
  return {8 * n + 47 + (34 + 8 * n - 1) / 4, 0};
}

constexpr FrameBits fd_frame_bits(std::uint32_t n, bool bit_rate_switch = true) {
  constexpr std::uint32_t kArb = 17, kArbStuff = (kArb - 1) / 4, kTail = 13;
  const std::uint32_t ctrl_data = 5 + 8 * n;
  const std::uint32_t data_stuff = (kArb + ctrl_data - 1) / 4 - kArbStuff;
  const std::uint32_t crc = n <= 16 ? 4 + 17 + 6 : 4 + 21 + 7;
  const std::uint32_t data = ctrl_data + data_stuff + crc;
  if (!bit_rate_switch)
    return {kArb + kArbStuff + data + kTail, 0};
  return {kArb + kArbStuff + kTail, data};
}

constexpr double frame_time_s(const FrameBits& b, const BitTiming& t) {
  return b.nominal * t.nominal_bit_s + b.data * t.data_bit_s;
}

// One periodic message of a bus budget.
struct LoadItem {
  const char* name = "";
  std::uint32_t payload_bytes = 0;
  bool fd = false;  // CAN FD with bit-rate switch; false: classic
  double rate_Hz = 0.0;
};

constexpr double item_time_s(const LoadItem& m, const BitTiming& t) {
  return frame_time_s(m.fd ? fd_frame_bits(m.payload_bytes) : classic_frame_bits(m.payload_bytes),
                      t);
}

// Fraction of bus time the items occupy (1.0 = saturated), worst-case stuffing.
constexpr double bus_load(const LoadItem* items, std::size_t count, const BitTiming& t) {
  double busy_s_per_s = 0.0;
  for (std::size_t i = 0; i < count; ++i)
    busy_s_per_s += item_time_s(items[i], t) * items[i].rate_Hz;
  return busy_s_per_s;
}

}  // namespace ffdrive::can
