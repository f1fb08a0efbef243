/*
 * ssfw: the device side of the softshape serial line protocol, version 1 (see ssfw.h and
 * docs/hardware.md). Portable C99, no dynamic memory, no floating point.
 */
#include "ssfw.h"

#include <string.h>

/* ------------------------------------------------------------------------ text helpers */

typedef struct {
    char buf[SSFW_MAX_LINE + 2];
    size_t n;
    int full;
} text_t;

static void put(text_t *t, const char *s) {
    while (*s) {
        if (t->n >= SSFW_MAX_LINE - 3) { /* room for "*CC" */
            t->full = 1;
            return;
        }
        t->buf[t->n++] = *s++;
    }
}

static void put_long(text_t *t, long v) {
    char d[24];
    int k = 0;
    unsigned long u = v < 0 ? (unsigned long)(-(v + 1)) + 1UL : (unsigned long)v;
    if (v < 0) put(t, "-");
    do {
        d[k++] = (char)('0' + (int)(u % 10UL));
        u /= 10UL;
    } while (u && k < 23);
    while (k) {
        char c[2] = {d[--k], 0};
        put(t, c);
    }
}

/* whole pascals as kPa with up to three decimals, trailing zeros dropped ("82.5") */
static void put_kpa(text_t *t, int32_t pa) {
    long whole = (long)pa / 1000L, frac = (long)pa % 1000L;
    put_long(t, whole);
    if (frac) {
        char d[5] = {'.', (char)('0' + frac / 100), (char)('0' + frac / 10 % 10),
                     (char)('0' + frac % 10), 0};
        int end = 3;
        while (end > 1 && d[end] == '0') d[end--] = 0;
        put(t, d);
    }
}

uint8_t ssfw_crc8(const uint8_t *data, size_t n) {
    uint8_t c = 0;
    size_t i;
    int b;
    for (i = 0; i < n; i++) {
        c ^= data[i];
        for (b = 0; b < 8; b++) c = (uint8_t)((c & 0x80u) ? ((unsigned)c << 1) ^ 0x07u : ((unsigned)c << 1));
    }
    return c;
}

static void send(ssfw_state *st, text_t *t) {
    static const char hex[] = "0123456789ABCDEF";
    uint8_t c = ssfw_crc8((const uint8_t *)t->buf, t->n);
    t->buf[t->n++] = '*';
    t->buf[t->n++] = hex[c >> 4];
    t->buf[t->n++] = hex[c & 15u];
    t->buf[t->n++] = '\n';
    st->hal.write(st->hal.ctx, t->buf, t->n);
}

/* ------------------------------------------------------------------------ outputs */

static void drive(ssfw_state *st, int ch, int32_t pa) {
    if (pa < 0) pa = 0; /* never outside [0, max], whatever the caller computed */
    if (pa > st->cfg.max_pa[ch]) pa = st->cfg.max_pa[ch];
    if (pa != st->output[ch]) {
        st->output[ch] = pa;
        st->hal.set_output(st->hal.ctx, ch, pa);
    }
}

void ssfw_vent(ssfw_state *st) {
    int i;
    for (i = 0; i < st->cfg.n_channels; i++) {
        st->command[i] = 0;
        st->output[i] = -1; /* force the write */
        drive(st, i, 0);
    }
    st->watchdog_armed = 0;
    st->n_vents++;
}

static void slew(ssfw_state *st, uint64_t now_us) {
    int i;
    uint64_t dt = now_us > st->last_poll_us ? now_us - st->last_poll_us : 0;
    int64_t step = (int64_t)st->cfg.slew_pa_per_s * (int64_t)(dt > 100000000ULL ? 100000000ULL : dt) / 1000000;
    st->last_poll_us = now_us;
    for (i = 0; i < st->cfg.n_channels; i++) {
        int64_t want = st->command[i], out = st->output[i];
        if (st->cfg.slew_pa_per_s > 0) {
            if (want > out + step) want = out + step;
            if (want < out - step) want = out - step;
        }
        drive(st, i, (int32_t)want);
    }
}

/* ------------------------------------------------------------------------ replies */

static void set_text(char *dst, size_t cap, const char *src) {
    size_t i = 0;
    for (; src[i] && i < cap; i++) dst[i] = (src[i] >= 0x20 && src[i] <= 0x7E && src[i] != '*') ? src[i] : '?';
    dst[i] = 0;
}

static void send_fault(ssfw_state *st) {
    text_t t = {{0}, 0, 0};
    put(&t, "FAULT ");
    put(&t, st->fault_code);
    if (st->fault_text[0]) {
        put(&t, " ");
        put(&t, st->fault_text);
    }
    send(st, &t);
}

/* vent, latch the fault and report it */
static void latch(ssfw_state *st, const char *code, const char *text) {
    ssfw_vent(st);
    st->faulted = 1;
    set_text(st->fault_code, 32, code);
    set_text(st->fault_text, SSFW_FAULT_TEXT, text);
    send_fault(st);
}

static void send_ack(ssfw_state *st, long seq) {
    text_t t = {{0}, 0, 0};
    int i;
    put(&t, "ACK ");
    put_long(&t, seq);
    for (i = 0; i < st->cfg.n_channels; i++) {
        int32_t m = st->hal.read_pressure(st->hal.ctx, i);
        if (m > SSFW_MAX_PRESSURE) m = SSFW_MAX_PRESSURE;
        if (m < -SSFW_MAX_PRESSURE) m = -SSFW_MAX_PRESSURE;
        put(&t, " ");
        put_long(&t, m);
    }
    send(st, &t);
}

static int format_ok(const ssfw_state *st, text_t *t) {
    int i, same = 1;
    t->n = 0;
    t->full = 0;
    put(t, "OK softshape-fw ");
    put(t, st->cfg.firmware_version);
    put(t, " proto=");
    put_long(t, st->cfg.protocol_version);
    put(t, " channels=");
    put_long(t, st->cfg.n_channels);
    put(t, " max_kpa=");
    for (i = 1; i < st->cfg.n_channels; i++) same &= st->cfg.max_pa[i] == st->cfg.max_pa[0];
    for (i = 0; i < (same ? 1 : st->cfg.n_channels); i++) {
        if (i) put(t, ",");
        put_kpa(t, st->cfg.max_pa[i]);
    }
    if (st->cfg.watchdog_ms) {
        put(t, " watchdog_ms=");
        put_long(t, (long)st->cfg.watchdog_ms);
    }
    return t->full ? -1 : 0;
}

/* ------------------------------------------------------------------------ parsing */

static int is_hex(char c) {
    return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'F') || (c >= 'a' && c <= 'f');
}

static int hex_val(char c) {
    return c <= '9' ? c - '0' : (c <= 'F' ? c - 'A' + 10 : c - 'a' + 10);
}

/* an unsigned decimal of 1..max_digits digits; -1 if not */
static long parse_uint(const char *s, size_t n, size_t max_digits) {
    long v = 0;
    size_t i;
    if (n < 1 || n > max_digits) return -1;
    for (i = 0; i < n; i++) {
        if (s[i] < '0' || s[i] > '9') return -1;
        v = v * 10 + (s[i] - '0');
    }
    return v;
}

#define MAX_TOKENS (SSFW_MAX_CHANNELS + 4)

typedef struct {
    const char *p[MAX_TOKENS];
    size_t n[MAX_TOKENS];
    int count; /* > MAX_TOKENS: too many */
} tokens_t;

static int tok_is(const tokens_t *t, int i, const char *s) {
    return t->n[i] == strlen(s) && memcmp(t->p[i], s, t->n[i]) == 0;
}

static void tokenize(const char *body, size_t n, tokens_t *t) {
    size_t i = 0;
    t->count = 0;
    while (i <= n) {
        size_t j = i;
        while (j < n && body[j] != ' ') j++;
        if (t->count < MAX_TOKENS) {
            t->p[t->count] = body + i;
            t->n[t->count] = j - i;
        }
        t->count++;
        i = j + 1;
    }
}

static void reject(ssfw_state *st, const char *code, const char *text) {
    st->n_rejected++;
    st->last_kind = SSFW_LINE_REJECTED;
    latch(st, code, text);
}

/* the pressures of a SET: their count, or -1 if one is not a number */
static int set_values(const tokens_t *t, int32_t *v) {
    int i, n = t->count - 2;
    if (n > SSFW_MAX_CHANNELS) return -1;
    for (i = 0; i < n; i++) {
        long x = parse_uint(t->p[i + 2], t->n[i + 2], 7);
        if (x < 0) return -1;
        v[i] = (int32_t)x;
    }
    return n;
}

static void handle_set(ssfw_state *st, const int32_t *v, int n, long seq, uint64_t now_us) {
    int i;
    char text[SSFW_FAULT_TEXT + 1];
    text_t m = {{0}, 0, 0};
    st->last_kind = SSFW_LINE_SET;
    st->last_n = n;
    for (i = 0; i < n; i++) st->last_values[i] = v[i];
    st->last_command_us = now_us;
    if (st->faulted) {
        send_fault(st); /* latched: not applied */
        return;
    }
    if (n != st->cfg.n_channels) {
        put(&m, "");
        put_long(&m, n);
        put(&m, " pressures for ");
        put_long(&m, st->cfg.n_channels);
        put(&m, " channels");
        m.buf[m.n] = 0;
        latch(st, "CHANNELS", m.buf);
        return;
    }
    for (i = 0; i < n; i++) {
        if (v[i] > st->cfg.max_pa[i]) {
            put(&m, "channel ");
            put_long(&m, i + 1);
            put(&m, " command ");
            put_long(&m, v[i]);
            put(&m, " Pa above max ");
            put_long(&m, st->cfg.max_pa[i]);
            put(&m, " Pa");
            m.buf[m.n] = 0;
            latch(st, "RANGE", m.buf);
            return;
        }
    }
    st->watchdog_armed = 0;
    for (i = 0; i < n; i++) {
        st->command[i] = v[i];
        if (v[i] > 0) st->watchdog_armed = 1;
    }
    slew(st, now_us);
    /* the measured pressures after the new setpoints: an overpressure answers the SET */
    if (st->cfg.overpressure_margin_pa >= 0) {
        for (i = 0; i < n; i++) {
            int32_t p = st->hal.read_pressure(st->hal.ctx, i);
            if ((int64_t)p > (int64_t)st->cfg.max_pa[i] + st->cfg.overpressure_margin_pa) {
                put(&m, "channel ");
                put_long(&m, i + 1);
                put(&m, " measured ");
                put_long(&m, p);
                put(&m, " Pa above max ");
                put_long(&m, st->cfg.max_pa[i]);
                put(&m, " Pa");
                m.buf[m.n] = 0;
                set_text(text, SSFW_FAULT_TEXT, m.buf);
                latch(st, "OVERPRESSURE", text);
                return;
            }
        }
    }
    send_ack(st, seq);
}

void ssfw_handle_line(ssfw_state *st, const char *line, size_t n, uint64_t now_us) {
    size_t i, star = 0;
    int stars = 0;
    long seq = -1;
    tokens_t t;
    int32_t v[SSFW_MAX_CHANNELS];
    int nv = 0;
    st->n_lines++;
    st->last_kind = SSFW_LINE_OTHER;
    if (n && line[n - 1] == '\r') n--;
    if (n == 0) {
        reject(st, "SYNTAX", "empty line");
        return;
    }
    if (n > SSFW_MAX_LINE) {
        reject(st, "SYNTAX", "line longer than 255 bytes");
        return;
    }
    for (i = 0; i < n; i++) {
        unsigned char c = (unsigned char)line[i];
        if (c < 0x20 || c > 0x7E) {
            reject(st, "SYNTAX", "non-printable byte");
            return;
        }
        if (c == '*') {
            stars++;
            star = i;
        }
    }
    if (stars == 0) {
        reject(st, "CHECKSUM", "no '<star><checksum>' at the end of the line");
        return;
    }
    if (stars > 1) {
        reject(st, "SYNTAX", "more than one star in the line");
        return;
    }
    if (n - star - 1 != 2 || !is_hex(line[star + 1]) || !is_hex(line[star + 2])) {
        reject(st, "CHECKSUM", "checksum is not two hexadecimal digits");
        return;
    }
    if (ssfw_crc8((const uint8_t *)line, star) !=
        (uint8_t)(hex_val(line[star + 1]) * 16 + hex_val(line[star + 2]))) {
        reject(st, "CHECKSUM", "bad checksum");
        return;
    }
    /* the body: tokens separated by exactly one space */
    if (star == 0 || line[0] == ' ' || line[star - 1] == ' ') {
        reject(st, "SYNTAX", "tokens must be separated by exactly one space");
        return;
    }
    for (i = 1; i < star; i++) {
        if (line[i] == ' ' && line[i - 1] == ' ') {
            reject(st, "SYNTAX", "tokens must be separated by exactly one space");
            return;
        }
    }
    tokenize(line, star, &t);
    if (t.count > MAX_TOKENS) {
        reject(st, "SYNTAX", "too many fields (at most 24 channels)");
        return;
    }
    if (tok_is(&t, 0, "HELLO")) {
        long v = t.count == 3 && tok_is(&t, 1, "softshape") && t.p[2][0] != '0'
                     ? parse_uint(t.p[2], t.n[2], 4)
                     : -1;
        text_t m = {{0}, 0, 0};
        if (v < 1) {
            reject(st, "SYNTAX", "HELLO takes 'softshape <protocol version>'");
            return;
        }
        st->last_kind = SSFW_LINE_HELLO;
        if (v != st->cfg.protocol_version) {
            put(&m, "supported protocol version ");
            put_long(&m, st->cfg.protocol_version);
            m.buf[m.n] = 0;
            latch(st, "VERSION", m.buf);
            return;
        }
        st->session = 1;
        st->faulted = 0;
        st->fault_code[0] = st->fault_text[0] = 0;
        format_ok(st, &m);
        send(st, &m);
        return;
    }
    if (tok_is(&t, 0, "SET") || tok_is(&t, 0, "READ") || tok_is(&t, 0, "VENT")) {
        int is_set = tok_is(&t, 0, "SET");
        if (is_set ? t.count < 3 : t.count != 2) {
            reject(st, "SYNTAX", is_set ? "SET needs a sequence number and pressures" : "READ and VENT take a sequence number");
            return;
        }
        seq = parse_uint(t.p[1], t.n[1], 5);
        if (seq < 0 || seq > 65535) {
            reject(st, "SYNTAX", "sequence number not an integer in [0, 65535]");
            return;
        }
        if (is_set && (nv = set_values(&t, v)) < 0) {
            reject(st, "SYNTAX", "pressures: 1 to 24 non-negative integers of at most 7 digits");
            return;
        }
        if (!st->session) {
            latch(st, "STATE", "no HELLO yet");
            return;
        }
        if (is_set) {
            handle_set(st, v, nv, seq, now_us);
            return;
        }
        st->last_command_us = now_us;
        st->last_kind = tok_is(&t, 0, "VENT") ? SSFW_LINE_VENT : SSFW_LINE_READ;
        if (st->last_kind == SSFW_LINE_VENT) ssfw_vent(st);
        send_ack(st, seq);
        return;
    }
    if (tok_is(&t, 0, "OK") || tok_is(&t, 0, "ACK") || tok_is(&t, 0, "FAULT")) {
        reject(st, "SYNTAX", "a device-to-host message from the host");
        return;
    }
    reject(st, "SYNTAX", "unknown message");
}

void ssfw_feed(ssfw_state *st, const char *data, size_t n, uint64_t now_us) {
    size_t i;
    for (i = 0; i < n; i++) {
        char c = data[i];
        if (c == '\n') {
            if (st->overflow)
                ssfw_handle_line(st, st->line, SSFW_MAX_LINE + 1, now_us); /* too long */
            else
                ssfw_handle_line(st, st->line, st->len, now_us);
            st->len = 0;
            st->overflow = 0;
        } else if (st->len < sizeof st->line) {
            st->line[st->len++] = c;
        } else {
            st->overflow = 1;
        }
    }
}

void ssfw_poll(ssfw_state *st, uint64_t now_us) {
    int i;
    slew(st, now_us);
    if (st->faulted) return;
    if (st->cfg.watchdog_ms && st->watchdog_armed &&
        now_us - st->last_command_us > (uint64_t)st->cfg.watchdog_ms * 1000u) {
        text_t m = {{0}, 0, 0};
        put(&m, "no command for ");
        put_long(&m, (long)st->cfg.watchdog_ms);
        put(&m, " ms; vented");
        m.buf[m.n] = 0;
        latch(st, "WATCHDOG", m.buf);
        return;
    }
    if (st->cfg.overpressure_margin_pa >= 0) {
        for (i = 0; i < st->cfg.n_channels; i++) {
            int32_t p = st->hal.read_pressure(st->hal.ctx, i);
            if ((int64_t)p > (int64_t)st->cfg.max_pa[i] + st->cfg.overpressure_margin_pa) {
                latch(st, "OVERPRESSURE", "a measured pressure above its channel's maximum");
                return;
            }
        }
    }
}

int ssfw_init(ssfw_state *st, const ssfw_config *cfg, const ssfw_hal *hal, uint64_t now_us) {
    int i;
    text_t t;
    memset(st, 0, sizeof *st);
    if (!cfg || !hal || !hal->write || !hal->set_output || !hal->read_pressure) return -1;
    if (cfg->n_channels < 1 || cfg->n_channels > SSFW_MAX_CHANNELS) return -1;
    if (!cfg->firmware_version || !cfg->firmware_version[0] || cfg->protocol_version < 1) return -1;
    for (i = 0; i < cfg->n_channels; i++)
        if (cfg->max_pa[i] < 1 || cfg->max_pa[i] > SSFW_MAX_PRESSURE) return -1;
    if (cfg->slew_pa_per_s < 0) return -1;
    st->cfg = *cfg;
    st->hal = *hal;
    if (format_ok(st, &t) != 0) return -1; /* the OK line must fit */
    st->last_poll_us = st->last_command_us = now_us;
    ssfw_vent(st);
    return 0;
}
