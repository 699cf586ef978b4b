/* Command handling: every command of docs/protocol.md, answered into a caller buffer. */
#include <string.h>

#include "dalink.h"

void da_device_init(da_device_t *dev, const da_board_t *board) {
    memset(dev, 0, sizeof *dev);
    dev->board = board;
    dev->device_id = DA_UNSET_DEVICE_ID;
    dev->rate_hz = DA_RATE_DEFAULT_HZ;
    dev->oversampling = 1;
    dev->streaming = true;
    da_rx_init(&dev->rx);
}

size_t da_device_info(const da_device_t *dev, uint16_t seq, uint8_t *out, size_t out_cap) {
    uint8_t p[31];
    p[0] = DA_PROTOCOL_VERSION;
    p[1] = DA_FW_MAJOR;
    p[2] = DA_FW_MINOR;
    p[3] = DA_FW_PATCH;
    da_put_u32(p + 4, dev->build_id);
    da_put_u32(p + 8, dev->device_id);
    da_put_u16(p + 12, dev->rate_hz);
    da_put_u32(p + 14, da_period_us(dev->rate_hz));
    p[18] = dev->oversampling;
    p[19] = dev->streaming ? 1 : 0;
    da_put_u32(p + 20, dev->baud);
    memcpy(p + 24, dev->pins, DA_JOINTS);
    p[30] = dev->reset_cause;
    return da_frame_pack(DA_INFO, seq, p, sizeof p, out, out_cap);
}

static size_t reply_error(uint8_t command, uint16_t seq, da_error_t code, uint8_t *out,
                          size_t cap) {
    uint8_t p[2] = {command, (uint8_t)code};
    return da_frame_pack(DA_ERROR, seq, p, sizeof p, out, cap);
}

/* A command the device refuses: counted like any other bad frame, answered with ERROR. */
static size_t refuse(da_device_t *dev, const da_frame_t *cmd, da_error_t code, uint8_t *out,
                     size_t cap) {
    dev->rx_bad_frames++;
    dev->rx_error_pending = true;
    return reply_error(cmd->type, cmd->seq, code, out, cap);
}

static size_t reply_ack(const da_frame_t *cmd, uint8_t *out, size_t cap) {
    return da_frame_pack(DA_ACK, cmd->seq, &cmd->type, 1, out, cap);
}

static bool f32_is_finite(const uint8_t *le) {
    /* IEEE 754 binary32: all-ones exponent means infinity or NaN. */
    return (da_get_u32(le) & 0x7F800000ul) != 0x7F800000ul;
}

static size_t reply_cal(const da_device_t *dev, uint16_t seq, uint8_t *out, size_t cap) {
    uint8_t p[1 + DA_CAL_BYTES];
    memset(p, 0, sizeof p);
    if (dev->cal_valid) {
        p[0] = 1;
        memcpy(p + 1, dev->cal, DA_CAL_BYTES);
    }
    return da_frame_pack(DA_CAL, seq, p, sizeof p, out, cap);
}

static size_t reply_stats(const da_device_t *dev, uint16_t seq, uint8_t *out, size_t cap) {
    da_stats_t s;
    dev->board->read_sample_stats(dev->board->ctx, &s);
    uint8_t p[20];
    da_put_u32(p, s.samples);
    da_put_u32(p + 4, s.tx_dropped);
    da_put_u32(p + 8, s.adc_overruns);
    da_put_u32(p + 12, dev->rx_bad_frames);
    da_put_u32(p + 16, dev->rx_overflows);
    return da_frame_pack(DA_STATS, seq, p, sizeof p, out, cap);
}

/* Applies a new rate/oversampling pair when both are legal and fit together. */
static da_error_t set_sampling(da_device_t *dev, uint16_t rate_hz, uint8_t oversampling) {
    if (rate_hz < DA_RATE_MIN_HZ || rate_hz > DA_RATE_MAX_HZ) {
        return DA_ERR_OUT_OF_RANGE;
    }
    uint16_t max_rate = da_max_rate_hz(oversampling);
    if (max_rate == 0 || rate_hz > max_rate) {
        return DA_ERR_OUT_OF_RANGE;
    }
    dev->rate_hz = rate_hz;
    dev->oversampling = oversampling;
    dev->board->set_sampling(dev->board->ctx, rate_hz, oversampling);
    return DA_OK;
}

/* Payload bytes each command needs at least. */
static int min_payload(uint8_t type) {
    switch (type) {
    case DA_CMD_START:
    case DA_CMD_STOP:
    case DA_CMD_GET_INFO:
    case DA_CMD_READ_CAL:
    case DA_CMD_RESET_STATS:
    case DA_CMD_GET_STATS:
        return 0;
    case DA_CMD_SET_RATE:
        return 2;
    case DA_CMD_SET_OVERSAMPLING:
        return 1;
    case DA_CMD_PING:
    case DA_CMD_SET_DEVICE_ID:
        return 4;
    case DA_CMD_WRITE_CAL:
        return DA_CAL_BYTES;
    default:
        return -1;
    }
}

static size_t handle(da_device_t *dev, const da_frame_t *cmd, uint8_t *out, size_t cap) {
    const da_board_t *b = dev->board;
    const uint8_t *p = cmd->payload;
    int need = min_payload(cmd->type);
    if (need < 0) {
        return refuse(dev, cmd, DA_ERR_UNKNOWN_TYPE, out, cap);
    }
    if (cmd->payload_len < need) {
        return refuse(dev, cmd, DA_ERR_BAD_LENGTH, out, cap);
    }
    da_error_t err = DA_OK;
    switch (cmd->type) {
    case DA_CMD_START:
    case DA_CMD_STOP:
        dev->streaming = cmd->type == DA_CMD_START;
        b->set_streaming(b->ctx, dev->streaming);
        break;
    case DA_CMD_SET_RATE:
        err = set_sampling(dev, da_get_u16(p), dev->oversampling);
        break;
    case DA_CMD_SET_OVERSAMPLING:
        err = set_sampling(dev, dev->rate_hz, p[0]);
        break;
    case DA_CMD_GET_INFO:
        return da_device_info(dev, cmd->seq, out, cap);
    case DA_CMD_PING: {
        uint8_t pong[8];
        memcpy(pong, p, 4);
        da_put_u32(pong + 4, b->now_us(b->ctx));
        return da_frame_pack(DA_PONG, cmd->seq, pong, sizeof pong, out, cap);
    }
    case DA_CMD_READ_CAL:
        return reply_cal(dev, cmd->seq, out, cap);
    case DA_CMD_WRITE_CAL:
        if (p[0] != 1) {
            err = DA_ERR_OUT_OF_RANGE;
            break;
        }
        for (uint8_t i = 0; i < 2 * DA_JOINTS; i++) {
            if (!f32_is_finite(p + 1 + 4 * i)) {
                err = DA_ERR_OUT_OF_RANGE;
            }
        }
        if (err == DA_OK) {
            memcpy(dev->cal, p, DA_CAL_BYTES);
            dev->cal_valid = true;
            b->store_cal(b->ctx, dev->cal);
        }
        break;
    case DA_CMD_RESET_STATS:
        dev->rx_bad_frames = 0;
        dev->rx_overflows = 0;
        b->reset_sample_stats(b->ctx);
        break;
    case DA_CMD_GET_STATS:
        return reply_stats(dev, cmd->seq, out, cap);
    case DA_CMD_SET_DEVICE_ID:
        dev->device_id = da_get_u32(p);
        b->store_device_id(b->ctx, dev->device_id);
        break;
    default:
        break;
    }
    if (err != DA_OK) {
        return refuse(dev, cmd, err, out, cap);
    }
    return reply_ack(cmd, out, cap);
}

size_t da_device_rx_byte(da_device_t *dev, uint8_t byte, uint8_t *out, size_t out_cap) {
    da_frame_t frame;
    da_error_t err = DA_OK;
    switch (da_rx_push(&dev->rx, byte, &frame, &err)) {
    case DA_RX_FRAME:
        return handle(dev, &frame, out, out_cap);
    case DA_RX_ERROR:
        if (err == DA_ERR_TOO_LONG) {
            dev->rx_overflows++;
        } else {
            dev->rx_bad_frames++;
        }
        dev->rx_error_pending = true;
        /* The frame could not be read far enough to know its type or seq. */
        return reply_error(0, 0, err, out, out_cap);
    default:
        return 0;
    }
}

bool da_device_take_rx_error(da_device_t *dev) {
    bool pending = dev->rx_error_pending;
    dev->rx_error_pending = false;
    return pending;
}
