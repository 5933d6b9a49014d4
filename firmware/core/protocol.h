// labkit rig protocol 1.5 (firmware/PROTOCOL.md): payload = type u8 | seq u16 |
// body, frame = payload | crc16 (little-endian) -> COBS -> 0x00.
#ifndef LABKIT_PROTOCOL_H
#define LABKIT_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

namespace labkit {

const uint8_t PROTOCOL_MAJOR = 1;
const uint8_t PROTOCOL_MINOR = 5;  // 1.1: relay mode; 1.2: board-side plans, ACK busy;
                                   // 1.3: multi-level pseudo-random plans; 1.4: sweeps;
                                   // 1.5: state feedback on an observer

const size_t MAX_PAYLOAD = 64;
const size_t HEADER_LEN = 3;                        // type + seq
const size_t MAX_BODY = MAX_PAYLOAD - HEADER_LEN;   // 61
const size_t MAX_FRAME = MAX_PAYLOAD + 2;           // payload + crc
const size_t MAX_ENCODED = MAX_FRAME + MAX_FRAME / 254 + 1;  // COBS, no delimiter
const size_t MAX_WIRE = MAX_ENCODED + 1;            // with the 0x00 delimiter

enum MsgType {
    // host -> board
    MSG_HELLO = 0x01,
    MSG_SET_MODE = 0x02,
    MSG_SET_VOLTAGE = 0x03,
    MSG_SET_REFERENCE = 0x04,
    MSG_SET_GAINS = 0x05,
    MSG_STREAM = 0x06,
    MSG_PING = 0x07,
    MSG_CLEAR_WATCHDOG = 0x08,
    MSG_STOP = 0x09,
    MSG_SET_RELAY = 0x0A,  // since 1.1
    MSG_SET_PLAN = 0x0B,   // since 1.2
    MSG_PLAN_LEVEL = 0x0C, // since 1.2
    MSG_RUN_PLAN = 0x0D,   // since 1.2
    MSG_PLAN_QUERY = 0x0E, // since 1.2
    MSG_SET_SWEEP = 0x0F,  // since 1.4
    MSG_SET_STATE_MODEL = 0x10,  // since 1.5
    MSG_SET_STATE_GAINS = 0x11,  // since 1.5
    // board -> host
    MSG_INFO = 0x81,
    MSG_SAMPLE = 0x82,
    MSG_ACK = 0x83,
    MSG_PONG = 0x84,
    MSG_STATUS = 0x85,
    MSG_PLAN_EVENT = 0x86  // since 1.2
};

const uint8_t ACK_OK = 0;
const uint8_t ACK_BAD_VALUE = 1;
const uint8_t ACK_REFUSED = 2;
const uint8_t ACK_BUSY = 3;  // since 1.2: a plan is running

const uint8_t PLAN_IDLE = 0;     // PLAN_EVENT states
const uint8_t PLAN_RUNNING = 1;
const uint8_t PLAN_DONE = 2;
const uint8_t PLAN_ABORTED = 3;
const uint8_t PLAN_BY_WATCHDOG = 1;  // PLAN_EVENT reasons for PLAN_ABORTED
const uint8_t PLAN_BY_HOST = 2;      // STOP or SET_MODE during the plan
const uint8_t MAX_PLAN_LEVELS = 16;

const uint8_t FLAG_WATCHDOG = 0x01;
const uint8_t FLAG_STOPPED = 0x02;
const uint8_t FLAG_SATURATED = 0x04;
const uint8_t FLAG_PLAN = 0x08;  // since 1.2: the tick belongs to a running plan

const size_t INFO_NAME_LEN = 16;

// Body length of a message type, or -1 for an unknown type.
int body_length(uint8_t type);
inline bool is_host_message(uint8_t type) { return type >= 0x01 && type <= 0x11; }

struct Frame {
    uint8_t type;
    uint16_t seq;
    uint8_t body_len;
    uint8_t body[MAX_BODY];
};

// Little-endian field access (portable; no unaligned loads).
void put_u16(uint8_t* p, uint16_t v);
void put_u32(uint8_t* p, uint32_t v);
void put_f32(uint8_t* p, float v);
uint16_t get_u16(const uint8_t* p);
uint32_t get_u32(const uint8_t* p);
float get_f32(const uint8_t* p);

// Encodes a frame onto the wire (COBS + trailing 0x00) into `out` (capacity
// `cap`, MAX_WIRE is always enough). Returns the wire length, or 0 if the body
// is too long or `out` too small. Does not check the body length for the type.
size_t encode_frame(uint8_t type, uint16_t seq, const uint8_t* body, size_t body_len,
                    uint8_t* out, size_t cap);

enum DecodeResult { DECODE_OK = 0, DECODE_BAD_COBS, DECODE_BAD_CRC, DECODE_BAD_LENGTH };

// Decodes one COBS block (between delimiters, without the 0x00).
DecodeResult decode_frame(const uint8_t* encoded, size_t len, Frame& frame);

// Byte-by-byte decoder. Resynchronises at every 0x00; a block that is too
// long, badly COBS-coded, of the wrong length for its type or with a bad CRC
// is rejected and counted. Empty blocks (0x00 0x00) are ignored silently.
class FrameDecoder {
public:
    FrameDecoder() : len_(0), overflow_(false), rejected_(0) {}
    // Returns true when `frame` holds a newly accepted frame.
    bool feed(uint8_t byte, Frame& frame);
    uint16_t rejected() const { return rejected_; }
    void reset() { len_ = 0; overflow_ = false; }

private:
    uint8_t buf_[MAX_ENCODED];
    size_t len_;
    bool overflow_;
    uint16_t rejected_;  // saturates at 0xFFFF
};

}  // namespace labkit

#endif
