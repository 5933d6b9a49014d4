#include "protocol.h"

#include <string.h>

#include "cobs.h"
#include "crc16.h"

namespace labkit {

int body_length(uint8_t type) {
    switch (type) {
        case MSG_HELLO: return 0;
        case MSG_SET_MODE: return 1;
        case MSG_SET_VOLTAGE: return 4;
        case MSG_SET_REFERENCE: return 4;
        case MSG_SET_GAINS: return 6 * 4 + 1;
        case MSG_STREAM: return 1 + 2;
        case MSG_PING: return 4;
        case MSG_CLEAR_WATCHDOG: return 0;
        case MSG_STOP: return 0;
        case MSG_SET_RELAY: return 3 * 4;
        case MSG_SET_PLAN: return 1 + 4 + 2 + 1 + 2 + 4 + 4 + 4;
        case MSG_PLAN_LEVEL: return 1 + 4 + 4;
        case MSG_RUN_PLAN: return 0;
        case MSG_PLAN_QUERY: return 0;
        case MSG_SET_SWEEP: return 4 + 4 + 4 + 4 + 4;
        case MSG_SET_STATE_MODEL: return 10 * 4;
        case MSG_SET_STATE_GAINS: return 5 * 4 + 1;
        case MSG_INFO: return 1 + 1 + 2 + 1 + static_cast<int>(INFO_NAME_LEN);
        case MSG_SAMPLE: return 4 + 4 + 4 + 4 + 1;
        case MSG_ACK: return 2;
        case MSG_PONG: return 4;
        case MSG_STATUS: return 1 + 2 + 2;
        case MSG_PLAN_EVENT: return 1 + 1 + 4 + 4;
        default: return -1;
    }
}

void put_u16(uint8_t* p, uint16_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
}

void put_u32(uint8_t* p, uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}

void put_f32(uint8_t* p, float v) {
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    put_u32(p, bits);
}

uint16_t get_u16(const uint8_t* p) {
    return static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8));
}

uint32_t get_u32(const uint8_t* p) {
    uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
    return v;
}

float get_f32(const uint8_t* p) {
    const uint32_t bits = get_u32(p);
    float v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

size_t encode_frame(uint8_t type, uint16_t seq, const uint8_t* body, size_t body_len,
                    uint8_t* out, size_t cap) {
    if (body_len > MAX_BODY) return 0;
    uint8_t raw[MAX_FRAME];
    raw[0] = type;
    put_u16(raw + 1, seq);
    if (body_len) memcpy(raw + HEADER_LEN, body, body_len);
    const size_t payload_len = HEADER_LEN + body_len;
    put_u16(raw + payload_len, crc16(raw, payload_len));
    if (cap < 1) return 0;
    const size_t n = cobs_encode(raw, payload_len + 2, out, cap - 1);
    if (n == 0) return 0;
    out[n] = 0x00;
    return n + 1;
}

DecodeResult decode_frame(const uint8_t* encoded, size_t len, Frame& frame) {
    uint8_t raw[MAX_FRAME];
    const int n = cobs_decode(encoded, len, raw, sizeof raw);
    if (n < 0) return DECODE_BAD_COBS;
    if (n < static_cast<int>(HEADER_LEN + 2)) return DECODE_BAD_LENGTH;
    const size_t payload_len = static_cast<size_t>(n) - 2;
    if (crc16(raw, payload_len) != get_u16(raw + payload_len)) return DECODE_BAD_CRC;
    const int expected = body_length(raw[0]);
    if (expected < 0 || payload_len - HEADER_LEN != static_cast<size_t>(expected)) {
        return DECODE_BAD_LENGTH;
    }
    frame.type = raw[0];
    frame.seq = get_u16(raw + 1);
    frame.body_len = static_cast<uint8_t>(expected);
    memcpy(frame.body, raw + HEADER_LEN, static_cast<size_t>(expected));
    return DECODE_OK;
}

bool FrameDecoder::feed(uint8_t byte, Frame& frame) {
    if (byte != 0x00) {
        if (len_ < sizeof buf_) {
            buf_[len_++] = byte;
        } else {
            overflow_ = true;
        }
        return false;
    }
    // Delimiter: judge the block collected so far, then start afresh.
    bool ok = false;
    if (overflow_) {
        if (rejected_ != 0xFFFF) ++rejected_;
    } else if (len_ > 0) {
        ok = decode_frame(buf_, len_, frame) == DECODE_OK;
        if (!ok && rejected_ != 0xFFFF) ++rejected_;
    }
    len_ = 0;
    overflow_ = false;
    return ok;
}

}  // namespace labkit
