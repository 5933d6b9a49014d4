// The portable labkit rig core: include this one header.
#ifndef LABKIT_CORE_H
#define LABKIT_CORE_H
#include "board.h"
#include "cobs.h"
#include "crc16.h"
#include "pid.h"
#include "protocol.h"
#include "relay.h"
#include "state_feedback.h"
#endif
