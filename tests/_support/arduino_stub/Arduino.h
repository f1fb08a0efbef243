// A declaration-only stub of the Arduino API used by firmware/arduino/softshape_fw, so that
// the tests can compile the sketch with the host's C++ compiler (no board, nothing linked).
#pragma once
#include <stddef.h>
#include <stdint.h>

#define OUTPUT 1
#define INPUT 0
#define A0 14
#define A1 15
#define A2 16

void pinMode(uint8_t pin, uint8_t mode);
void analogWrite(uint8_t pin, int value);
int analogRead(uint8_t pin);
uint32_t micros(void);

struct SerialStub {
    void begin(unsigned long baud);
    int available(void);
    int read(void);
    size_t write(const uint8_t *data, size_t n);
};
extern SerialStub Serial;
