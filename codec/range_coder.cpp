#include "codec/range_coder.h"

namespace ooc::codec {

namespace {
constexpr uint32_t kTop = 1u << 24;
// Probabilities stay inside [kMin, 2^15 - kMin] so that both symbols keep a non-empty subrange.
constexpr uint32_t kMin = 31;
inline uint32_t clamp_p(uint32_t p) { return p < kMin ? kMin : (p > (1u << BitModel::kBits) - kMin ? (1u << BitModel::kBits) - kMin : p); }
}  // namespace

void RangeEncoder::shift_low() {
  // The top byte of low is final unless a carry may still reach it: bytes of 0xff wait in the cache.
  if (static_cast<uint32_t>(low_) < 0xff000000u || (low_ >> 32) != 0) {
    const auto carry = static_cast<uint8_t>(low_ >> 32);
    uint8_t byte = cache_;
    do {
      // The very first byte is the initial cache, always 0 (a carry cannot reach it): not written.
      if (!first_) out_.push_back(static_cast<uint8_t>(byte + carry));
      first_ = false;
      byte = 0xff;
    } while (--cache_size_ != 0);
    cache_ = static_cast<uint8_t>(low_ >> 24);
  }
  ++cache_size_;
  low_ = (low_ & 0x00ffffffu) << 8;
}

RangeEncoder::RangeEncoder(std::vector<uint8_t>& out, Estimate estimate) : out_(out), start_(out.size()), estimate_(estimate) {
  encode_direct(static_cast<uint32_t>(estimate), 1);
}

void RangeEncoder::encode(BitModel& m, int bit) {
  const uint32_t bound = (range_ >> BitModel::kBits) * clamp_p(m.p0(estimate_));
  if (bit == 0) {
    range_ = bound;
  } else {
    low_ += bound;
    range_ -= bound;
  }
  m.update(bit);
  while (range_ < kTop) {
    range_ <<= 8;
    shift_low();
  }
}

void RangeEncoder::encode_direct(uint32_t value, int n) {
  for (int i = n - 1; i >= 0; --i) {
    range_ >>= 1;
    if ((value >> i) & 1) low_ += range_;
    while (range_ < kTop) {
      range_ <<= 8;
      shift_low();
    }
  }
}

void RangeEncoder::finish() {
  // The shortest flush: the value in [low, low + range) with the most trailing zero bits, whose zero
  // bytes are then dropped (the decoder reads zeros past the end).
  const uint64_t last = low_ + range_ - 1;
  for (int k = 32; k >= 0; --k) {
    const uint64_t mask = (uint64_t{1} << k) - 1;
    const uint64_t v = (low_ + mask) & ~mask;
    if (v <= last) {
      low_ = v;
      break;
    }
  }
  for (int i = 0; i < 5; ++i) shift_low();
  while (out_.size() > start_ && out_.back() == 0) out_.pop_back();
}

RangeDecoder::RangeDecoder(std::span<const uint8_t> in) : in_(in) {
  // The encoder's first byte (always 0) is implied.
  for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next_byte();
  estimate_ = decode_direct(1) == 0 ? Estimate::mixed : Estimate::slow;
}

int RangeDecoder::decode(BitModel& m) {
  const uint32_t bound = (range_ >> BitModel::kBits) * clamp_p(m.p0(estimate_));
  int bit;
  if (code_ < bound) {
    range_ = bound;
    bit = 0;
  } else {
    code_ -= bound;
    range_ -= bound;
    bit = 1;
  }
  m.update(bit);
  while (range_ < kTop) {
    range_ <<= 8;
    code_ = (code_ << 8) | next_byte();
  }
  return bit;
}

uint32_t RangeDecoder::decode_direct(int n) {
  uint32_t v = 0;
  for (int i = 0; i < n; ++i) {
    range_ >>= 1;
    const uint32_t bit = code_ >= range_ ? 1u : 0u;
    if (bit) code_ -= range_;
    v = (v << 1) | bit;
    while (range_ < kTop) {
      range_ <<= 8;
      code_ = (code_ << 8) | next_byte();
    }
  }
  return v;
}

}  // namespace ooc::codec
