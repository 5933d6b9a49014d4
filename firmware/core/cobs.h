// Consistent Overhead Byte Stuffing (COBS). The encoded data contains no 0x00;
// the caller appends the 0x00 frame delimiter.
#ifndef LABKIT_COBS_H
#define LABKIT_COBS_H

#include <stddef.h>
#include <stdint.h>

namespace labkit {

// Largest encoded size of `len` input bytes (without the delimiter).
inline size_t cobs_max_encoded(size_t len) { return len + len / 254 + 1; }

// Encodes `len` bytes of `in` into `out` (capacity `cap`). Returns the encoded
// length, or 0 if `out` is too small.
size_t cobs_encode(const uint8_t* in, size_t len, uint8_t* out, size_t cap);

// Decodes `len` encoded bytes (no delimiter) into `out` (capacity `cap`).
// Returns the decoded length, or -1 on a bad code (a 0x00 inside, a block
// running past the end) or if `out` is too small.
int cobs_decode(const uint8_t* in, size_t len, uint8_t* out, size_t cap);

}  // namespace labkit

#endif
