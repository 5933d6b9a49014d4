#include "cobs.h"

namespace labkit {

size_t cobs_encode(const uint8_t* in, size_t len, uint8_t* out, size_t cap) {
    if (cap < cobs_max_encoded(len)) return 0;
    // As on Wikipedia: a full 0xFF block opens a new block only if input follows,
    // so input ending in a 254-byte run gets no trailing 0x01 block.
    size_t code_at = 0;  // where the current block's code byte goes
    size_t o = 1;
    uint8_t code = 1;
    bool open = true;    // a block is open and needs its code written
    for (size_t i = 0; i < len; ++i) {
        if (!open) {     // previous block was a full 0xFF one
            code_at = o++;
            code = 1;
            open = true;
        }
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                open = false;
            }
        }
    }
    if (open) out[code_at] = code;
    return o;
}

int cobs_decode(const uint8_t* in, size_t len, uint8_t* out, size_t cap) {
    size_t i = 0;
    size_t o = 0;
    while (i < len) {
        const uint8_t code = in[i++];
        if (code == 0) return -1;
        const size_t n = static_cast<size_t>(code) - 1;
        if (i + n > len) return -1;  // block runs past the end
        for (size_t k = 0; k < n; ++k) {
            if (in[i] == 0 || o >= cap) return -1;
            out[o++] = in[i++];
        }
        if (code != 0xFF && i < len) {
            if (o >= cap) return -1;
            out[o++] = 0;
        }
    }
    return static_cast<int>(o);
}

}  // namespace labkit
