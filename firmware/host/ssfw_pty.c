/*
 * ssfw_pty: the firmware core (../core/ssfw.c) as a device on a POSIX pseudo-terminal, with
 * simulated proportional regulators (first-order lags with static gain errors), for tests and
 * dry runs without hardware. Prints "PORT <slave path>" on stdout, then serves the protocol on
 * the pseudo-terminal until its standard input closes.
 *
 * Options (all optional):
 *   --channels N  --max-pa P1,P2,...  --watchdog-ms W  --slew-pa-s S  --margin-pa M
 *   --tau-s T  --gains G1,G2,...  --residual-pa R1,R2,...  --fw VERSION  --proto V
 *   --mode normal|silent|garbage|bad-checksum|wrong-seq|fault|late  --after N  --late-s L
 *   --seed N  --sim-clock   (time from stdin: the program writes "T?", reads "T <seconds>")
 *
 * Events on stdout, one per line, for the harness: "R <hex>" received line, "C p1 ..." a
 * SET in a session, "H" a HELLO, "V <n>" vents so far, "F <code> <text>" / "F" a fault
 * latched / cleared, "S <t> <s1> ..." regulator setpoints [Pa] at time t [s], "Y <k>" the
 * answer to "Y <k>" on stdin (a synchronisation point).
 */
#define _XOPEN_SOURCE 600
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "../core/ssfw.h"

enum { M_NORMAL, M_SILENT, M_GARBAGE, M_BADSUM, M_WRONGSEQ, M_FAULT, M_LATE };
static const char *MODES[] = {"normal", "silent", "garbage", "bad-checksum", "wrong-seq", "fault", "late"};

static struct {
    int master, sim_clock, mode, late_done;
    long after, n_set_ok, n_set_rx;
    double late_s, tau_s, now, t_state;
    double gain[SSFW_MAX_CHANNELS], p[SSFW_MAX_CHANNELS], sp[SSFW_MAX_CHANNELS];
    unsigned long rng, vents_seen;
    int faulted_seen;
    char in[4096];
    size_t in_len;
    ssfw_state st;
} D;

static void event(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
#include <stdarg.h>
static void event(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
    putchar('\n');
    fflush(stdout);
}

static double real_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* one line from stdin ("T <s>" or "Y <k>"); 0 on end of input */
static int stdin_line(char *out, size_t cap) {
    for (;;) {
        char *nl = memchr(D.in, '\n', D.in_len);
        if (nl) {
            size_t n = (size_t)(nl - D.in);
            if (n >= cap) n = cap - 1;
            memcpy(out, D.in, n);
            out[n] = 0;
            memmove(D.in, nl + 1, D.in_len - (size_t)(nl - D.in) - 1);
            D.in_len -= (size_t)(nl - D.in) + 1;
            return 1;
        }
        ssize_t r = read(0, D.in + D.in_len, sizeof D.in - D.in_len);
        if (r <= 0) return 0;
        D.in_len += (size_t)r;
    }
}

static int handle_control(const char *line) {
    if (line[0] == 'Y') {
        event("%s", line);
        return 1;
    }
    return 0;
}

static double clock_now(void) {
    char line[128];
    if (!D.sim_clock) return real_now();
    event("T?");
    while (stdin_line(line, sizeof line)) {
        if (line[0] == 'T') return strtod(line + 1, NULL);
        handle_control(line);
    }
    exit(0); /* the harness went away */
}

/* ---------------------------------------------------------------- simulated regulators */

static void advance(double now) {
    int i;
    double dt = now - D.t_state;
    for (i = 0; i < D.st.cfg.n_channels; i++) {
        if (D.tau_s <= 0.0)
            D.p[i] = D.sp[i];
        else
            D.p[i] = D.sp[i] + (D.p[i] - D.sp[i]) * exp(-(dt > 0 ? dt : 0) / D.tau_s);
    }
    D.t_state = now;
}

static void report_setpoints(void) {
    char buf[1024];
    int i, k = snprintf(buf, sizeof buf, "S %.17g", D.now);
    for (i = 0; i < D.st.cfg.n_channels; i++) k += snprintf(buf + k, sizeof buf - (size_t)k, " %.17g", D.sp[i]);
    event("%s", buf);
}

static void hal_set_output(void *ctx, int ch, int32_t pa) {
    (void)ctx;
    advance(D.now);
    D.sp[ch] = (double)pa * D.gain[ch];
    report_setpoints();
}

static int32_t hal_read_pressure(void *ctx, int ch) {
    (void)ctx;
    advance(D.now);
    if (D.mode == M_FAULT && D.n_set_rx > D.after && ch == 0)
        return (int32_t)(1.1 * D.st.cfg.max_pa[0]); /* injected: a sensor reading too high */
    return (int32_t)rint(D.p[ch]);
}

static unsigned long rnd(void) {
    D.rng = D.rng * 6364136223846793005UL + 1442695040888963407UL;
    return D.rng >> 33;
}

static void pty_write(const char *data, size_t n) {
    while (n) {
        ssize_t w = write(D.master, data, n);
        if (w < 0) {
            if (errno == EAGAIN || errno == EINTR) {
                usleep(200);
                continue;
            }
            return;
        }
        data += w;
        n -= (size_t)w;
    }
}

static void reframe(char *line, size_t *n) { /* recompute the checksum of "<body>*CC\n" */
    static const char hex[] = "0123456789ABCDEF";
    uint8_t c = ssfw_crc8((const uint8_t *)line, *n - 4);
    line[*n - 3] = hex[c >> 4];
    line[*n - 2] = hex[c & 15u];
}

/* the core's replies, with the injected faults of --mode */
static void hal_write(void *ctx, const char *data, size_t n) {
    char line[SSFW_MAX_LINE + 16];
    (void)ctx;
    if (D.st.last_kind == SSFW_LINE_SET && n > 4 && memcmp(data, "ACK ", 4) == 0) {
        D.n_set_ok++;
        if (D.mode != M_NORMAL && D.mode != M_FAULT && D.n_set_ok > D.after && n < sizeof line) {
            memcpy(line, data, n);
            if (D.mode == M_GARBAGE) {
                size_t k, m = 5 + rnd() % 35;
                for (k = 0; k < m; k++) {
                    line[k] = (char)(rnd() & 0xFF);
                    if (line[k] == '\n') line[k] = '?';
                }
                line[m] = '\n';
                pty_write(line, m + 1);
                return;
            }
            if (D.mode == M_BADSUM) {
                line[n - 2] = line[n - 2] == '0' ? '1' : '0';
                pty_write(line, n);
                return;
            }
            if (D.mode == M_WRONGSEQ) {
                char body[SSFW_MAX_LINE + 16];
                long seq = strtol(line + 4, NULL, 10);
                const char *rest = strchr(line + 4, ' ');
                int k = snprintf(body, sizeof body, "ACK %ld%.*s", (seq + 7) % 65536, (int)(line + n - 4 - rest), rest);
                size_t m = (size_t)k + 4;
                memcpy(body + k, "*00\n", 4);
                reframe(body, &m);
                pty_write(body, m);
                return;
            }
            if (D.mode == M_LATE && !D.late_done) {
                D.late_done = 1;
                usleep((useconds_t)(D.late_s * 1e6));
            }
        }
    }
    pty_write(data, n);
}

/* ---------------------------------------------------------------- events */

static void report_state(void) {
    if (D.st.n_vents != D.vents_seen) {
        D.vents_seen = D.st.n_vents;
        event("V %lu", D.vents_seen - 1); /* the vent at power-up is not counted */
    }
    if (D.st.faulted != D.faulted_seen) {
        D.faulted_seen = D.st.faulted;
        if (D.st.faulted)
            event("F %s %s", D.st.fault_code, D.st.fault_text);
        else
            event("F");
    }
}

static void on_line(const char *line, size_t n) {
    char hex[2 * (SSFW_MAX_LINE + 8) + 1];
    size_t i, k = 0;
    for (i = 0; i < n && k + 2 < sizeof hex; i++) k += (size_t)sprintf(hex + k, "%02x", (unsigned char)line[i]);
    event("R %s", hex);
    if (D.mode == M_SILENT && D.n_set_ok >= D.after) return; /* hung: reads, does nothing */
    if (n >= 4 && memcmp(line, "SET ", 4) == 0) D.n_set_rx++;
    D.now = clock_now();
    {
        unsigned long before = D.st.n_lines;
        D.st.last_kind = SSFW_LINE_OTHER;
        ssfw_feed(&D.st, line, n, (uint64_t)llround(D.now * 1e6)); /* as a board would */
        if (D.st.n_lines == before) return; /* part of an over-long line */
    }
    if (D.st.last_kind == SSFW_LINE_HELLO) event("H");
    if (D.st.last_kind == SSFW_LINE_SET) {
        char buf[512];
        int j, m = snprintf(buf, sizeof buf, "C");
        for (j = 0; j < D.st.last_n; j++) m += snprintf(buf + m, sizeof buf - (size_t)m, " %ld", (long)D.st.last_values[j]);
        event("%s", buf);
    }
    report_state();
}

static int parse_list(const char *s, double *out, int cap) {
    int n = 0;
    char *end;
    while (*s && n < cap) {
        out[n++] = strtod(s, &end);
        if (*end != ',') break;
        s = end + 1;
    }
    return n;
}

static void silent_write(void *ctx, const char *d, size_t n) {
    (void)ctx, (void)d, (void)n;
}

int main(int argc, char **argv) {
    ssfw_config cfg;
    ssfw_hal hal = {NULL, hal_write, hal_set_output, hal_read_pressure};
    double maxv[SSFW_MAX_CHANNELS], res[SSFW_MAX_CHANNELS] = {0};
    int i, n_max = 1, n_res = 0, n_gain = 0;
    char lbuf[SSFW_MAX_LINE + 8], ctl[128];
    size_t llen = 0;
    struct termios tio;

    memset(&cfg, 0, sizeof cfg);
    cfg.n_channels = 3;
    cfg.protocol_version = SSFW_PROTOCOL_VERSION;
    cfg.firmware_version = "ssfw-1.0";
    cfg.overpressure_margin_pa = -1;
    maxv[0] = 150e3;
    D.rng = 1;
    D.tau_s = 0.5e-3;
    D.late_s = 0.1;
    for (i = 0; i < SSFW_MAX_CHANNELS; i++) D.gain[i] = 1.0;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : "";
        if (!strcmp(a, "--sim-clock")) { D.sim_clock = 1; continue; }
        i++;
        if (!strcmp(a, "--channels")) cfg.n_channels = atoi(v);
        else if (!strcmp(a, "--max-pa")) n_max = parse_list(v, maxv, SSFW_MAX_CHANNELS);
        else if (!strcmp(a, "--watchdog-ms")) cfg.watchdog_ms = (uint32_t)atol(v);
        else if (!strcmp(a, "--slew-pa-s")) cfg.slew_pa_per_s = (int32_t)atol(v);
        else if (!strcmp(a, "--margin-pa")) cfg.overpressure_margin_pa = (int32_t)atol(v);
        else if (!strcmp(a, "--tau-s")) D.tau_s = strtod(v, NULL);
        else if (!strcmp(a, "--gains")) n_gain = parse_list(v, D.gain, SSFW_MAX_CHANNELS);
        else if (!strcmp(a, "--residual-pa")) n_res = parse_list(v, res, SSFW_MAX_CHANNELS);
        else if (!strcmp(a, "--fw")) cfg.firmware_version = v;
        else if (!strcmp(a, "--proto")) cfg.protocol_version = atoi(v);
        else if (!strcmp(a, "--after")) D.after = atol(v);
        else if (!strcmp(a, "--late-s")) D.late_s = strtod(v, NULL);
        else if (!strcmp(a, "--seed")) D.rng = (unsigned long)atol(v) * 2654435761UL + 1;
        else if (!strcmp(a, "--mode")) {
            int m;
            for (m = 0; m < 7 && strcmp(v, MODES[m]); m++) {}
            if (m == 7) { fprintf(stderr, "unknown --mode %s\n", v); return 2; }
            D.mode = m;
        } else { fprintf(stderr, "unknown option %s\n", a); return 2; }
    }
    (void)n_gain;
    if (cfg.n_channels < 1 || cfg.n_channels > SSFW_MAX_CHANNELS) { fprintf(stderr, "bad --channels\n"); return 2; }
    for (i = 0; i < cfg.n_channels; i++) cfg.max_pa[i] = (int32_t)floor(maxv[n_max == 1 ? 0 : i]);

    D.master = posix_openpt(O_RDWR | O_NOCTTY);
    if (D.master < 0 || grantpt(D.master) || unlockpt(D.master)) { perror("pty"); return 1; }
    {
        int slave = open(ptsname(D.master), O_RDWR | O_NOCTTY);
        if (slave < 0 || tcgetattr(slave, &tio)) { perror("pty slave"); return 1; }
        cfmakeraw(&tio);
        tcsetattr(slave, TCSANOW, &tio);
        close(slave);
    }
    fcntl(D.master, F_SETFL, fcntl(D.master, F_GETFL) | O_NONBLOCK);
    D.now = D.t_state = clock_now();
    if (ssfw_init(&D.st, &cfg, &hal, (uint64_t)llround(D.now * 1e6)) != 0) {
        fprintf(stderr, "bad configuration\n");
        return 2;
    }
    D.vents_seen = D.st.n_vents;
    if (n_res) { /* a previous session left these pressures (no watchdog): replay it, quietly */
        char body[SSFW_MAX_LINE], line[SSFW_MAX_LINE + 8];
        int k = snprintf(body, sizeof body, "SET 0");
        D.st.hal.write = silent_write;
        k = snprintf(line, sizeof line, "HELLO softshape %d", cfg.protocol_version);
        snprintf(line + k, sizeof line - (size_t)k, "*%02X", ssfw_crc8((const uint8_t *)line, (size_t)k));
        ssfw_handle_line(&D.st, line, strlen(line), 0);
        k = snprintf(body, sizeof body, "SET 0");
        for (i = 0; i < cfg.n_channels; i++) k += snprintf(body + k, sizeof body - (size_t)k, " %ld", (long)res[n_res == 1 ? 0 : i]);
        snprintf(body + k, sizeof body - (size_t)k, "*%02X", ssfw_crc8((const uint8_t *)body, (size_t)k));
        ssfw_handle_line(&D.st, body, strlen(body), (uint64_t)llround(D.now * 1e6));
        for (i = 0; i < cfg.n_channels; i++) D.p[i] = D.sp[i];
        D.st.hal.write = hal_write;
        D.st.session = 0;
        D.n_set_ok = D.n_set_rx = 0;
    }
    event("PORT %s", ptsname(D.master));
    report_setpoints();
    for (;;) {
        fd_set rd;
        struct timeval tv = {0, 20000}; /* poll the watchdog every 20 ms at least */
        FD_ZERO(&rd);
        FD_SET(0, &rd);
        FD_SET(D.master, &rd);
        if (D.in_len == 0 && select(D.master + 1, &rd, NULL, NULL, &tv) < 0 && errno != EINTR) return 1;
        if (D.in_len || FD_ISSET(0, &rd)) {
            if (!stdin_line(ctl, sizeof ctl)) return 0; /* harness gone: stop */
            handle_control(ctl);
        }
        if (FD_ISSET(D.master, &rd)) {
            char buf[512];
            ssize_t r = read(D.master, buf, sizeof buf);
            for (i = 0; i < (int)(r > 0 ? r : 0); i++) {
                if (llen < sizeof lbuf) lbuf[llen++] = buf[i];
                if (buf[i] == '\n' || llen == sizeof lbuf) { /* a line, or an over-long run */
                    on_line(lbuf, llen);
                    llen = 0;
                }
            }
        }
        if (!(D.mode == M_SILENT && D.n_set_ok >= D.after)) {
            D.now = clock_now();
            ssfw_poll(&D.st, (uint64_t)llround(D.now * 1e6));
            report_state();
        }
    }
}
