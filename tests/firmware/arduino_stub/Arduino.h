/* Just enough of the Arduino core to compile the sketch on the host (tests/firmware). */
#ifndef ARDUINO_STUB_H
#define ARDUINO_STUB_H
#include <stddef.h>
#include <stdint.h>
#define HIGH 1
#define LOW 0
#define OUTPUT 1
void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t value);
void analogWrite(uint8_t pin, int value);
unsigned long millis(void);
struct SerialStub {
    void begin(unsigned long baud);
    int available(void);
    size_t readBytes(char *buffer, size_t length);
    size_t write(const uint8_t *data, size_t length);
};
extern SerialStub Serial;
#endif
