/*
 * ssfw: the device side of the softshape serial line protocol, version 1 (docs/hardware.md,
 * section 1), as portable C99 without dynamic memory: line assembly, CRC-8 framing, HELLO /
 * SET / READ / VENT, sequence echo, pressure limits and slew, watchdog venting, latched faults.
 *
 * The board supplies a ssfw_hal (write bytes, set one output, read one pressure) and calls
 * ssfw_feed() with received bytes and ssfw_poll() often (every millisecond or so), both with
 * a monotonic time in microseconds.
 */
#ifndef SSFW_H
#define SSFW_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SSFW_PROTOCOL_VERSION 1
#define SSFW_MAX_CHANNELS 24
#define SSFW_MAX_LINE 255            /* body, '*' and checksum, without the terminator */
#define SSFW_MAX_PRESSURE 9999999L   /* largest magnitude of a pressure value [Pa] */
#define SSFW_FAULT_TEXT 80

typedef struct {
    void *ctx;
    /* send bytes to the host (a whole framed line at a time) */
    void (*write)(void *ctx, const char *data, size_t n);
    /* drive one regulator's setpoint [Pa gauge], 0 <= pa <= the channel's maximum */
    void (*set_output)(void *ctx, int channel, int32_t pa);
    /* the measured pressure of one channel [Pa gauge] (may be negative: sensor offset) */
    int32_t (*read_pressure)(void *ctx, int channel);
} ssfw_hal;

typedef struct {
    int n_channels;                       /* 1 ... SSFW_MAX_CHANNELS */
    int32_t max_pa[SSFW_MAX_CHANNELS];    /* upper bound of every channel [Pa], >= 1 */
    uint32_t watchdog_ms;                 /* 0: no watchdog */
    int32_t slew_pa_per_s;                /* largest output rate [Pa/s]; 0: none */
    int32_t overpressure_margin_pa;       /* FAULT OVERPRESSURE above max + margin; < 0: off */
    int protocol_version;                 /* the version spoken (SSFW_PROTOCOL_VERSION) */
    const char *firmware_version;         /* [0-9A-Za-z._+-]{1,32} */
} ssfw_config;

typedef struct {
    ssfw_config cfg;
    ssfw_hal hal;
    char line[SSFW_MAX_LINE + 2];
    size_t len;
    int overflow;                         /* the current line is too long: skip to '\n' */
    int session;                          /* a HELLO was answered */
    int faulted;
    char fault_code[33];
    char fault_text[SSFW_FAULT_TEXT + 1];
    int32_t command[SSFW_MAX_CHANNELS];   /* the last accepted SET [Pa] */
    int32_t output[SSFW_MAX_CHANNELS];    /* what the regulators are driven to [Pa] */
    int watchdog_armed;
    uint64_t last_command_us;
    uint64_t last_poll_us;
    unsigned long n_lines;                /* lines handled */
    unsigned long n_rejected;             /* lines answered with a FAULT CHECKSUM / SYNTAX */
    unsigned long n_vents;                /* times every channel was vented */
    int last_kind;                        /* the last line: one of SSFW_LINE_* */
    int last_n;                           /* its pressures (a SET in a session) */
    int32_t last_values[SSFW_MAX_CHANNELS];
} ssfw_state;

/* what the last handled line was (diagnostics, test harnesses) */
#define SSFW_LINE_REJECTED (-1) /* not a valid message: FAULT CHECKSUM / SYNTAX */
#define SSFW_LINE_OTHER 0
#define SSFW_LINE_HELLO 1
#define SSFW_LINE_SET 2 /* a well-formed SET in a session (applied or not) */
#define SSFW_LINE_READ 3
#define SSFW_LINE_VENT 4

/* CRC-8/SMBUS: polynomial 0x07, init 0, no reflection, no final XOR (0xF4 for "123456789") */
uint8_t ssfw_crc8(const uint8_t *data, size_t n);

/* configure, vent every channel (the safe state at power-up); 0, or -1 for a bad config */
int ssfw_init(ssfw_state *st, const ssfw_config *cfg, const ssfw_hal *hal, uint64_t now_us);

/* received bytes: complete lines are handled (and answered) as they end */
void ssfw_feed(ssfw_state *st, const char *data, size_t n, uint64_t now_us);

/* one complete line without its terminator ('\r' allowed at its end) */
void ssfw_handle_line(ssfw_state *st, const char *line, size_t n, uint64_t now_us);

/* slew the outputs towards the command, check the watchdog and the overpressure */
void ssfw_poll(ssfw_state *st, uint64_t now_us);

/* vent every channel now (outputs and command to 0, watchdog disarmed) */
void ssfw_vent(ssfw_state *st);

#ifdef __cplusplus
}
#endif

#endif /* SSFW_H */
