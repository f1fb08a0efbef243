// softshape_fw: the softshape serial line protocol (docs/hardware.md) on an Arduino-class
// board driving proportional pressure regulators: one PWM (or DAC) output per channel sets a
// regulator's command voltage, one ADC input per channel reads its pressure monitor output.
//
// Build: copy (or link) firmware/core/ssfw.c and ssfw.h into this folder, then compile and
// upload with the Arduino IDE or `arduino-cli compile --fqbn arduino:avr:uno softshape_fw`.
// Wiring, filtering and calibration of the constants below: docs/hardware.md, section 5.
#include <Arduino.h>

#include "ssfw.h"

// ---------------------------------------------------------------- board configuration
#define N_CHANNELS 3
static const uint8_t OUT_PIN[N_CHANNELS] = {3, 5, 6};      // PWM -> RC filter -> amplifier
static const uint8_t ADC_PIN[N_CHANNELS] = {A0, A1, A2};   // regulator monitor (divided)
static const int32_t MAX_PA[N_CHANNELS] = {150000, 150000, 150000};  // channel bounds [Pa]
// command: PWM duty 0 ... OUT_FULL maps to 0 ... OUT_FULL_SCALE_PA (the regulator's range)
static const long OUT_FULL = 255;
static const long OUT_FULL_SCALE_PA = 200000;
// read-back: ADC 0 ... ADC_FULL maps to ADC_ZERO_PA ... ADC_FULL_SCALE_PA (monitor output)
static const long ADC_FULL = 1023;
static const long ADC_ZERO_PA = 0;
static const long ADC_FULL_SCALE_PA = 200000;
#define WATCHDOG_MS 100        // advertised to the host; vents when commands stop
#define SLEW_PA_PER_S 0        // the firmware's own slew limit (0: the host's only)
#define OVERPRESSURE_MARGIN_PA 10000
#define BAUD 115200

static ssfw_state fw;

static void hal_write(void *ctx, const char *data, size_t n) {
    (void)ctx;
    Serial.write(reinterpret_cast<const uint8_t *>(data), n);
}

static void hal_set_output(void *ctx, int ch, int32_t pa) {
    (void)ctx;
    long duty = (long)((int64_t)pa * OUT_FULL / OUT_FULL_SCALE_PA);
    if (duty < 0) duty = 0;
    if (duty > OUT_FULL) duty = OUT_FULL;
    analogWrite(OUT_PIN[ch], (int)duty);
}

static int32_t hal_read_pressure(void *ctx, int ch) {
    (void)ctx;
    long raw = analogRead(ADC_PIN[ch]);
    return (int32_t)(ADC_ZERO_PA + (int64_t)raw * (ADC_FULL_SCALE_PA - ADC_ZERO_PA) / ADC_FULL);
}

// microseconds since start, 64-bit (micros() wraps after about 71 minutes)
static uint64_t now_us(void) {
    static uint32_t last = 0;
    static uint64_t high = 0;
    uint32_t t = micros();
    if (t < last) high += (uint64_t)1 << 32;
    last = t;
    return high | t;
}

void setup() {
    ssfw_config cfg;
    ssfw_hal hal = {nullptr, hal_write, hal_set_output, hal_read_pressure};
    for (int i = 0; i < N_CHANNELS; i++) {
        pinMode(OUT_PIN[i], OUTPUT);
        analogWrite(OUT_PIN[i], 0);  // vented before anything else
        cfg.max_pa[i] = MAX_PA[i];
    }
    cfg.n_channels = N_CHANNELS;
    cfg.watchdog_ms = WATCHDOG_MS;
    cfg.slew_pa_per_s = SLEW_PA_PER_S;
    cfg.overpressure_margin_pa = OVERPRESSURE_MARGIN_PA;
    cfg.protocol_version = SSFW_PROTOCOL_VERSION;
    cfg.firmware_version = "ssfw-1.0-arduino";
    Serial.begin(BAUD);
    if (ssfw_init(&fw, &cfg, &hal, now_us()) != 0) {
        for (;;) {
        }  // a configuration error: stay vented, never answer
    }
}

void loop() {
    char buf[64];
    int n = 0;
    while (Serial.available() > 0 && n < (int)sizeof buf) buf[n++] = (char)Serial.read();
    uint64_t t = now_us();
    if (n > 0) ssfw_feed(&fw, buf, (size_t)n, t);
    ssfw_poll(&fw, t);
}
