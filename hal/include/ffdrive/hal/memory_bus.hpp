#pragma once
// An in-memory CAN bus with the CanPort interface: the in-process simulator and the tests put
// the firmware and the plant on it, so they run the very protocol path the two programs run
// over SocketCAN vcan. Like a real bus (and like SocketCAN's default loopback to other
// sockets), a frame sent on one port is delivered to every other port, never back to its
// sender, in send order. Storage is fixed: each port's receive queue holds kQueueFrames; a
// frame arriving at a full queue is dropped for that port and counted (a socket's receive
// buffer overflowing). Single thread: no synchronisation.
//
// Fault injection for tests: take the bus down (send answers kNetworkDown), drop every frame
// with a given identifier, or drop what a predicate picks (random loss, bursts).

#include <array>
#include <cstddef>
#include <cstdint>

#include "ffdrive/hal/hal.hpp"

namespace ffdrive::hal {

class MemoryBus {
 public:
  static constexpr std::size_t kMaxPorts = 4;
  static constexpr std::size_t kQueueFrames = 256;

  class Port final : public CanPort {
   public:
    CanStatus send(const CanFrame& frame) override {
      if (bus_ == nullptr)
        return CanStatus::kGone;
      return bus_->deliver(*this, frame);
    }
    CanStatus receive(CanFrame& frame) override {
      if (bus_ == nullptr)
        return CanStatus::kGone;
      if (count_ == 0)
        return CanStatus::kWouldBlock;
      frame = queue_[head_];
      head_ = (head_ + 1) % kQueueFrames;
      --count_;
      return CanStatus::kOk;
    }
    std::size_t pending() const { return count_; }
    std::uint32_t overflows() const { return overflows_; }
    std::uint32_t sent() const { return sent_; }

   private:
    friend class MemoryBus;
    bool push(const CanFrame& f) {
      if (count_ == kQueueFrames) {
        ++overflows_;
        return false;
      }
      queue_[(head_ + count_) % kQueueFrames] = f;
      ++count_;
      return true;
    }
    MemoryBus* bus_ = nullptr;
    std::array<CanFrame, kQueueFrames> queue_{};
    std::size_t head_ = 0, count_ = 0;
    std::uint32_t overflows_ = 0, sent_ = 0;
  };

  MemoryBus() = default;
  MemoryBus(const MemoryBus&) = delete;
  MemoryBus& operator=(const MemoryBus&) = delete;

  // A new port on this bus; nullptr once kMaxPorts are taken.
  Port* open() {
    if (used_ == kMaxPorts)
      return nullptr;
    Port& p = ports_[used_++];
    p.bus_ = this;
    return &p;
  }

  void set_up(bool up) { up_ = up; }
  // Frames with this identifier vanish on the wire (0xFFFFFFFF: none).
  void drop_id(std::uint32_t id) { drop_id_ = id; }
  // A frame for which `fn(context, frame)` answers true vanishes on the wire (loss models in
  // tests: random loss, bursts). nullptr: none.
  using DropFn = bool (*)(void* context, const CanFrame& frame);
  void set_drop(DropFn fn, void* context) {
    drop_fn_ = fn;
    drop_ctx_ = context;
  }
  std::uint64_t frames() const { return frames_; }

 private:
  CanStatus deliver(Port& from, const CanFrame& f) {
    if (!up_)
      return CanStatus::kNetworkDown;
    if (f.len > 64 || (!f.fd && f.len > 8))
      return CanStatus::kError;  // the controller would refuse such a frame too
    ++from.sent_;
    ++frames_;
    if (f.id == drop_id_ || (drop_fn_ != nullptr && drop_fn_(drop_ctx_, f)))
      return CanStatus::kOk;
    for (std::size_t i = 0; i < used_; ++i) {
      if (&ports_[i] != &from)
        ports_[i].push(f);
    }
    return CanStatus::kOk;
  }

  std::array<Port, kMaxPorts> ports_{};
  std::size_t used_ = 0;
  bool up_ = true;
  std::uint32_t drop_id_ = 0xFFFFFFFFu;
  DropFn drop_fn_ = nullptr;
  void* drop_ctx_ = nullptr;
  std::uint64_t frames_ = 0;
};

}  // namespace ffdrive::hal
