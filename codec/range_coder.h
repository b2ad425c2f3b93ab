// Adaptive binary range coding (the LZMA design: 32-bit range, carry propagation through a cached
// byte), with 15-bit probabilities from a slow estimate, whose adaptation rate falls as a context sees
// more bits (from 1/4 to 1/128, as in AV1), and a fast one (BitModel): a context is learnt quickly and
// then coded close to its entropy, even for very skewed bits. The entropy coder under the wavelet
// coefficient streams and the base mesh: every decision is a bit coded with a context's adaptive
// probability, so that a stream stops anywhere on a byte boundary and its prefix still decodes the
// decisions it covers.
//
// Contracts: the encoder appends to a caller-owned byte vector; finish() flushes the fewest bytes that
// decode every bit encoded when the decoder reads zeros past the end (so a stream never ends in a
// zero byte, and the empty stream codes nothing or only likely zeros). The decoder reads a caller-owned
// byte span and never reads outside it: past the end it reads zero bytes and reports overrun(). The
// caller knows how many decisions a stream holds; in a stream cut short, every decision taken before
// overrun() became true is exactly the encoder's (the decoder's state depends on the bytes read
// only). No allocation in the decoder.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace ooc::codec {

// Which probability a stream codes its bits with: the mean of each context's two estimates (BitModel),
// or the slow estimate alone. The encoder chooses per stream (append_shorter_stream(), which the base
// and coefficient coders call) and RangeEncoder writes the choice as the stream's first bit, a direct
// one (0: mixed), which RangeDecoder reads.
enum class Estimate : uint8_t { mixed = 0, slow = 1 };

// An adaptive probability that the next bit is 0, in units of 1/32768, from two estimates: a slow one
// whose adaptation rate falls from 1/4 to 1/128 as the context sees more bits (it converges to a
// stationary context's probability, even a very skewed one) and a fast one at 1/8 (it follows
// statistics that drift along a chunk, as the zero flags and magnitudes of a scanned surface's level
// do). Their mean codes the public meshes about 1% smaller than the slow estimate alone; a smooth
// synthetic surface's chunks, closer to stationary, are smaller with the slow one (BENCHMARKS.md,
// "Dual-rate probabilities and adaptive escapes"). kernels/decode.cl repeats it.
struct BitModel {
  uint16_t slow = 1 << 14;
  uint16_t fast = 1 << 14;
  uint16_t seen = 0;
  static constexpr int kBits = 15;
  uint32_t p0(Estimate e) const { return e == Estimate::mixed ? (uint32_t{slow} + fast) >> 1 : slow; }
  void update(int bit) {
    const int slow_shift = seen < 4 ? 2 : seen < 16 ? 4 : seen < 64 ? 5 : seen < 256 ? 6 : 7;
    const int fast_shift = seen < 4 ? 2 : 3;
    if (seen < 256) ++seen;
    if (bit == 0) {
      slow = static_cast<uint16_t>(slow + (((1u << kBits) - slow) >> slow_shift));
      fast = static_cast<uint16_t>(fast + (((1u << kBits) - fast) >> fast_shift));
    } else {
      slow = static_cast<uint16_t>(slow - (slow >> slow_shift));
      fast = static_cast<uint16_t>(fast - (fast >> fast_shift));
    }
  }
};

class RangeEncoder {
 public:
  // Codes `estimate` as the stream's first bit.
  explicit RangeEncoder(std::vector<uint8_t>& out, Estimate estimate = Estimate::mixed);
  void encode(BitModel& m, int bit);
  // Bits of equal probability (no model), most significant first; n <= 32.
  void encode_direct(uint32_t value, int n);
  // Flushes: after this the bytes in `out` decode every bit encoded.
  void finish();
  // Bytes produced so far plus the pending ones (an upper bound of the final size).
  size_t bytes() const { return out_.size() - start_ + cache_size_ + 4; }

 private:
  void shift_low();
  std::vector<uint8_t>& out_;
  size_t start_;
  bool first_ = true;
  uint64_t low_ = 0;
  uint32_t range_ = 0xffffffffu;
  uint8_t cache_ = 0;
  uint64_t cache_size_ = 1;
  Estimate estimate_;
};

class RangeDecoder {
 public:
  // Reads the stream's estimate (its first bit).
  explicit RangeDecoder(std::span<const uint8_t> in);
  int decode(BitModel& m);
  uint32_t decode_direct(int n);
  // True when decoding needed bytes beyond the input.
  bool overrun() const { return overrun_; }
  size_t position() const { return pos_; }
  Estimate estimate() const { return estimate_; }

 private:
  uint8_t next_byte() {
    if (pos_ < in_.size()) return in_[pos_++];
    overrun_ = true;
    return 0;
  }
  std::span<const uint8_t> in_;
  size_t pos_ = 0;
  uint32_t range_ = 0xffffffffu;
  uint32_t code_ = 0;
  bool overrun_ = false;
  Estimate estimate_ = Estimate::mixed;
};

// Codes one stream with each estimate, `code(estimate, bytes)` appending it to `bytes`, and appends the
// shorter to `out` (the mixed one on a tie).
template <class Code>
void append_shorter_stream(std::vector<uint8_t>& out, Code&& code) {
  std::vector<uint8_t> mixed, slow;
  code(Estimate::mixed, mixed);
  code(Estimate::slow, slow);
  const std::vector<uint8_t>& best = slow.size() < mixed.size() ? slow : mixed;
  out.insert(out.end(), best.begin(), best.end());
}

}  // namespace ooc::codec
