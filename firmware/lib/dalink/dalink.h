/* dalink: the dummy's serial protocol v1 (docs/protocol.md), portable C99.
 *
 * Shared by the ATmega2560 firmware and the native tests. Only standard headers, no heap, no
 * VLAs; I/O goes through caller buffers and the board callbacks in da_board_t. Every function
 * whose result says whether it worked is marked DA_CHECK: ignoring it is a compile warning.
 */
#ifndef DALINK_H
#define DALINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__) || defined(__clang__)
#define DA_CHECK __attribute__((warn_unused_result))
#else
#define DA_CHECK
#endif

#define DA_PROTOCOL_VERSION 1u
#define DA_FW_MAJOR 1u
#define DA_FW_MINOR 0u
#define DA_FW_PATCH 0u

#define DA_JOINTS 6u
#define DA_HEADER_LEN 4u /* version, type, seq */
#define DA_CRC_LEN 2u
#define DA_MAX_BODY 64u
/* COBS adds one byte per 254 bytes of input, plus one. */
#define DA_COBS_MAX_ENCODED(n) ((n) + (n) / 254u + 1u)
/* Longest encoded frame without its 0x00 delimiter, and with it. */
#define DA_MAX_ENCODED DA_COBS_MAX_ENCODED(DA_MAX_BODY + DA_CRC_LEN)
#define DA_MAX_WIRE (DA_MAX_ENCODED + 1u)

/* Timer1 ticks at F_CPU / 64 = 250 kHz on the 16 MHz Mega: 4 us per tick. */
#define DA_TICK_HZ 250000ul
#define DA_RATE_MIN_HZ 10u
#define DA_RATE_MAX_HZ 1000u
#define DA_RATE_DEFAULT_HZ 100u
/* The highest rate for each oversampling factor and the resolution it gives (derivation in
 * docs/firmware.md). The host's emulator reads these through a generated module. */
#define DA_MAX_RATE_X1_HZ 1000u
#define DA_MAX_RATE_X4_HZ 500u
#define DA_MAX_RATE_X16_HZ 125u
#define DA_ADC_BITS_X1 10u
#define DA_ADC_BITS_X4 11u
#define DA_ADC_BITS_X16 12u
#define DA_UNSET_DEVICE_ID 0xFFFFFFFFul /* the EEPROM's erased state: no id set yet */

enum da_type {
    DA_SAMPLE = 0x01,
    DA_INFO = 0x02,
    DA_PONG = 0x03,
    DA_ACK = 0x04,
    DA_ERROR = 0x05,
    DA_CAL = 0x06,
    DA_STATS = 0x07,
    DA_CMD_START = 0x81,
    DA_CMD_STOP = 0x82,
    DA_CMD_SET_RATE = 0x83,
    DA_CMD_SET_OVERSAMPLING = 0x84,
    DA_CMD_GET_INFO = 0x85,
    DA_CMD_PING = 0x86,
    DA_CMD_READ_CAL = 0x87,
    DA_CMD_WRITE_CAL = 0x88,
    DA_CMD_RESET_STATS = 0x89,
    DA_CMD_GET_STATS = 0x8A,
    DA_CMD_SET_DEVICE_ID = 0x8B
};

typedef enum da_error {
    DA_OK = 0,
    DA_ERR_BAD_CRC = 1,
    DA_ERR_BAD_LENGTH = 2,
    DA_ERR_UNKNOWN_TYPE = 3,
    DA_ERR_OUT_OF_RANGE = 4,
    DA_ERR_BAD_VERSION = 5,
    DA_ERR_TOO_LONG = 6,
    DA_ERR_BAD_COBS = 7
} da_error_t;

/* SAMPLE flags. */
#define DA_FLAG_ADC_OVERRUN 0x01u
#define DA_FLAG_TX_DROPPED 0x02u
#define DA_FLAG_WDT_RESET 0x04u
#define DA_FLAG_CAL_STORED 0x08u
#define DA_FLAG_RX_ERROR 0x10u

/* ---- CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final XOR. ---- */
#define DA_CRC_INIT 0xFFFFu
uint16_t da_crc16_update(uint16_t crc, uint8_t byte);
uint16_t da_crc16(const uint8_t *data, size_t len);

/* ---- COBS ---- */
/* Encodes len bytes into out (capacity out_cap); returns the encoded length (>= 1), or 0 when
 * out is too small. No delimiter is written. */
DA_CHECK size_t da_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t out_cap);
/* Decodes len encoded bytes (no delimiter) into out; false on an invalid encoding (a 0x00 byte,
 * a code running past the end) or when out is too small. */
DA_CHECK bool da_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t out_cap,
                             size_t *out_len);

/* ---- Frames ---- */
typedef struct da_frame {
    uint8_t version;
    uint8_t type;
    uint16_t seq;
    uint8_t payload_len;
    uint8_t payload[DA_MAX_BODY - DA_HEADER_LEN];
} da_frame_t;

/* Packs one frame (header, payload, CRC, COBS, 0x00) into out; returns the wire length, or 0
 * when the payload is longer than a body allows or out is too small. */
DA_CHECK size_t da_frame_pack(uint8_t type, uint16_t seq, const uint8_t *payload, size_t len,
                              uint8_t *out, size_t out_cap);
/* Parses one encoded frame (the bytes between two delimiters, without them). */
DA_CHECK da_error_t da_frame_parse(const uint8_t *enc, size_t len, da_frame_t *frame);

/* Byte-at-a-time receiver: collects bytes up to each 0x00 and parses them. */
typedef struct da_rx {
    uint8_t buf[DA_MAX_ENCODED];
    uint8_t len;
    bool overflow;
} da_rx_t;

typedef enum da_rx_status { DA_RX_NONE, DA_RX_FRAME, DA_RX_ERROR } da_rx_status_t;

void da_rx_init(da_rx_t *rx);
/* Feeds one byte. DA_RX_FRAME: *frame holds a valid frame. DA_RX_ERROR: *error says why the
 * frame that just ended was rejected. Empty frames (0x00 after 0x00) are ignored. */
DA_CHECK da_rx_status_t da_rx_push(da_rx_t *rx, uint8_t byte, da_frame_t *frame, da_error_t *error);

/* ---- Samples ---- */
typedef struct da_sample {
    uint16_t seq;
    uint32_t t_us;
    uint16_t adc[DA_JOINTS];
    uint8_t adc_bits;
    uint8_t flags;
} da_sample_t;

#define DA_SAMPLE_WIRE_LEN 26u /* 4 + 18 + 2 = 24 bytes of body and CRC, +1 COBS, +1 delimiter */

DA_CHECK size_t da_sample_pack(const da_sample_t *sample, uint8_t *out, size_t out_cap);

/* ---- Sampling limits (docs/firmware.md) ---- */
/* Timer ticks per sampling period for a rate, rounded to the nearest tick. */
uint32_t da_period_ticks(uint16_t rate_hz);
uint32_t da_period_us(uint16_t rate_hz);
/* Highest rate at which `oversampling` conversions of all joints fit in one period; 0 for a
 * factor that is not 1, 4 or 16. */
uint16_t da_max_rate_hz(uint8_t oversampling);
/* Bits of a SAMPLE's adc values for a factor: 10, 11 or 12. */
uint8_t da_adc_bits(uint8_t oversampling);

/* ---- The device's command handling ---- */
typedef struct da_stats {
    uint32_t samples;
    uint32_t tx_dropped;
    uint32_t adc_overruns;
    uint32_t rx_bad_frames;
    uint32_t rx_overflows;
} da_stats_t;

#define DA_CAL_BYTES 49u /* format:u8 | 6 x (gain:f32 | offset:f32), as on the wire */

/* What the protocol needs from the board. Every callback is required. */
typedef struct da_board {
    void *ctx;
    uint32_t (*now_us)(void *ctx);
    /* Applies a rate and oversampling pair the caller has already checked. */
    void (*set_sampling)(void *ctx, uint16_t rate_hz, uint8_t oversampling);
    void (*set_streaming)(void *ctx, bool streaming);
    /* samples, tx_dropped and adc_overruns, counted by the sampling interrupt. */
    void (*read_sample_stats)(void *ctx, da_stats_t *stats);
    void (*reset_sample_stats)(void *ctx);
    /* Persist the table (DA_CAL_BYTES) or the device id; must not block for long. */
    void (*store_cal)(void *ctx, const uint8_t *cal);
    void (*store_device_id)(void *ctx, uint32_t device_id);
} da_board_t;

typedef struct da_device {
    const da_board_t *board;
    /* identity */
    uint32_t build_id;
    uint32_t device_id;
    uint32_t baud;
    uint8_t pins[DA_JOINTS];
    uint8_t reset_cause;
    /* configuration */
    uint16_t rate_hz;
    uint8_t oversampling;
    bool streaming;
    /* calibration table as stored (format byte first) */
    bool cal_valid;
    uint8_t cal[DA_CAL_BYTES];
    /* receive side */
    da_rx_t rx;
    uint32_t rx_bad_frames;
    uint32_t rx_overflows;
    bool rx_error_pending;
} da_device_t;

/* Sets the defaults (100 Hz, x1, streaming) and the receiver; the caller fills identity and
 * calibration fields afterwards. */
void da_device_init(da_device_t *dev, const da_board_t *board);
/* The INFO frame for `seq` (0 for the boot frame). */
DA_CHECK size_t da_device_info(const da_device_t *dev, uint16_t seq, uint8_t *out, size_t out_cap);
/* Feeds one received byte; when it completes a frame, writes the answer (ACK, INFO, ... or
 * ERROR) to out and returns its wire length, else returns 0. */
DA_CHECK size_t da_device_rx_byte(da_device_t *dev, uint8_t byte, uint8_t *out, size_t out_cap);
/* True once per malformed frame received since the last call (the SAMPLE RX_ERROR flag). */
bool da_device_take_rx_error(da_device_t *dev);

/* Little-endian helpers. */
void da_put_u16(uint8_t *p, uint16_t v);
void da_put_u32(uint8_t *p, uint32_t v);
uint16_t da_get_u16(const uint8_t *p);
uint32_t da_get_u32(const uint8_t *p);

#ifdef __cplusplus
}
#endif

#endif
