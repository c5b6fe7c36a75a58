// libFuzzer harness: the UART framing's streaming decoder (node/serial_frame.hpp) on arbitrary
// byte streams. Invariants:
//   - every delivered frame is a legal CAN frame (11-bit id, a length of its kind), its bytes
//     past the length zero;
//   - the encoding is canonical: the bytes that delivered a frame (its last
//     serial_encoded_size(f) bytes of input, marker first) are exactly encode_serial_frame(f),
//     and a fresh decoder given them delivers the same frame and nothing else;
//   - the counters add up: every delivery and every dropped frame began at a marker, garbage
//     bytes are never markers, frames counts the deliveries;
//   - a frame built from the input's first bytes, when legal, survives encode -> decode.
#include <cstring>
#include <vector>

#include "ffdrive/node/serial_frame.hpp"
#include "fuzz_common.hpp"

using namespace ffdrive;

namespace {

bool same(const hal::CanFrame& a, const hal::CanFrame& b) {
  return a.id == b.id && a.len == b.len && a.fd == b.fd && a.data == b.data;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  node::SerialFrameDecoder d;
  hal::CanFrame f;
  std::uint32_t delivered = 0, markers = 0;
  for (std::size_t i = 0; i < size; ++i) {
    markers += data[i] == node::kSerialMarker ? 1u : 0u;
    if (!d.feed(data[i], f))
      continue;
    ++delivered;
    FUZZ_CHECK(node::serial_frame_legal(f));
    for (std::size_t k = f.len; k < f.data.size(); ++k)
      FUZZ_CHECK(f.data[k] == 0u);
    const std::size_t n = node::serial_encoded_size(f);
    FUZZ_CHECK(n <= i + 1);
    std::uint8_t enc[node::kSerialMaxEncodedBytes];
    FUZZ_CHECK(node::encode_serial_frame(f, enc, sizeof enc) == n);
    FUZZ_CHECK(std::memcmp(enc, data + i + 1 - n, n) == 0);
    node::SerialFrameDecoder again;
    hal::CanFrame g;
    std::uint32_t out = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (again.feed(enc[k], g)) {
        ++out;
        FUZZ_CHECK(k + 1 == n && same(f, g));
      }
    }
    FUZZ_CHECK(out == 1u && again.stats().dropped_frames() == 0u);
  }
  const node::SerialDecodeStats& s = d.stats();
  FUZZ_CHECK(s.frames == delivered);
  FUZZ_CHECK(s.frames + s.dropped_frames() <= markers);
  FUZZ_CHECK(s.garbage_bytes <= size - markers);

  // Encode -> decode of a frame from the input: [id lo][id hi | fd<<7][len][data...].
  if (size >= 3) {
    hal::CanFrame h;
    h.id = static_cast<std::uint32_t>(data[0]) | (static_cast<std::uint32_t>(data[1] & 0x0Fu) << 8);
    h.fd = (data[1] & 0x80u) != 0u;
    h.len = static_cast<std::uint8_t>(data[2] % 65u);
    for (std::size_t k = 0; k < h.len && 3 + k < size; ++k)
      h.data[k] = data[3 + k];
    std::uint8_t enc[node::kSerialMaxEncodedBytes];
    const std::size_t n = node::encode_serial_frame(h, enc, sizeof enc);
    FUZZ_CHECK((n != 0) == node::serial_frame_legal(h));
    if (n != 0) {
      node::SerialFrameDecoder fresh;
      hal::CanFrame g;
      std::uint32_t out = 0;
      for (std::size_t k = 0; k < n; ++k) {
        FUZZ_CHECK(k == 0 || enc[k] != node::kSerialMarker);
        if (fresh.feed(enc[k], g)) {
          ++out;
          FUZZ_CHECK(same(g, h));
        }
      }
      FUZZ_CHECK(out == 1u);
    }
  }
  return 0;
}
