// Little-endian byte serialization with LEB128 varints: a writer that appends to a vector and a
// bounds-checked reader over a span, for the formats ooc writes (tile streams, the container).
//
// Contracts: the reader never reads outside its span; every get returns false (and leaves the
// reader failed) instead of reading past the end or accepting an over-long varint.
#pragma once

#include <cstdint>
#include <cstring>
#include <span>
#include <type_traits>
#include <vector>

namespace ooc {

// Zigzag: signed values as unsigned ones of about their magnitude (0, -1, 1, -2 -> 0, 1, 2, 3).
inline uint64_t zigzag(int64_t v) { return v >= 0 ? uint64_t(v) << 1 : ((uint64_t(-(v + 1))) << 1) | 1; }
inline int64_t unzigzag(uint64_t u) { return (u & 1) ? -int64_t(u >> 1) - 1 : int64_t(u >> 1); }

class ByteWriter {
 public:
  explicit ByteWriter(std::vector<uint8_t>& out) : out_(out) {}
  void varint(uint64_t v) {
    while (v >= 0x80) {
      out_.push_back(static_cast<uint8_t>(v | 0x80));
      v >>= 7;
    }
    out_.push_back(static_cast<uint8_t>(v));
  }
  void svarint(int64_t v) { varint(zigzag(v)); }
  template <class T>
  void put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    uint8_t b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));  // ooc targets little-endian machines (checked at configure time)
    out_.insert(out_.end(), b, b + sizeof(T));
  }
  void bytes(std::span<const uint8_t> b) { out_.insert(out_.end(), b.begin(), b.end()); }
  size_t size() const { return out_.size(); }

 private:
  std::vector<uint8_t>& out_;
};

class ByteReader {
 public:
  explicit ByteReader(std::span<const uint8_t> in) : in_(in) {}
  bool varint(uint64_t& v) {
    v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos_ >= in_.size()) return fail();
      const uint8_t b = in_[pos_++];
      if (shift == 63 && b > 1) return fail();
      v |= uint64_t(b & 0x7f) << shift;
      if (!(b & 0x80)) return true;
    }
    return fail();
  }
  bool svarint(int64_t& v) {
    uint64_t u = 0;
    if (!varint(u)) return false;
    v = unzigzag(u);
    return true;
  }
  template <class T>
  bool get(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (in_.size() - pos_ < sizeof(T)) return fail();
    std::memcpy(&v, in_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool skip(size_t n) {
    if (in_.size() - pos_ < n) return fail();
    pos_ += n;
    return true;
  }
  std::span<const uint8_t> rest() const { return in_.subspan(pos_); }
  size_t position() const { return pos_; }
  size_t remaining() const { return in_.size() - pos_; }
  bool ok() const { return ok_; }

 private:
  bool fail() {
    ok_ = false;
    return false;
  }
  std::span<const uint8_t> in_;
  size_t pos_ = 0;
  bool ok_ = true;
};

}  // namespace ooc
