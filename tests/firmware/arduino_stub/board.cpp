/* The stub board: pins recorded, the serial port fed from a buffer; drives the sketch from main(). */
#include "Arduino.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int pwm[64], digital[64];
static unsigned long now_ms;
static uint8_t rx[256];
static size_t rx_length;
static uint8_t tx[1024];
static size_t tx_length;
SerialStub Serial;

void pinMode(uint8_t, uint8_t) {}
void digitalWrite(uint8_t pin, uint8_t value) { digital[pin] = value; }
void analogWrite(uint8_t pin, int value) { pwm[pin] = value; }
unsigned long millis(void) { return now_ms; }
void SerialStub::begin(unsigned long) {}
int SerialStub::available(void) { return (int)rx_length; }
size_t SerialStub::readBytes(char *buffer, size_t length)
{
    size_t n = length < rx_length ? length : rx_length;
    memcpy(buffer, rx, n);
    memmove(rx, rx + n, rx_length - n);
    rx_length -= n;
    return n;
}
size_t SerialStub::write(const uint8_t *data, size_t length)
{
    memcpy(tx + tx_length, data, length);
    tx_length += length;
    return length;
}

void setup();
void loop();

/* stdin: lines "t_ms hex" (bytes arriving at t_ms); stdout per line: "hex-sent pwm9 pwm10 pwm11 vent4 vent5 vent6". */
int main()
{
    char line[1024];
    setup();
    while (fgets(line, sizeof line, stdin)) {
        char *hex = strchr(line, ' ');
        now_ms = strtoul(line, NULL, 10);
        rx_length = 0;
        if (hex) {
            unsigned byte;
            for (++hex; sscanf(hex, "%2x", &byte) == 1; hex += 2)
                rx[rx_length++] = (uint8_t)byte;
        }
        tx_length = 0;
        for (int i = 0; i < 4; ++i)
            loop();
        for (size_t i = 0; i < tx_length; ++i)
            printf("%02x", tx[i]);
        printf(" %d %d %d %d %d %d\n", pwm[9], pwm[10], pwm[11], digital[4], digital[5], digital[6]);
        fflush(stdout);
    }
    return 0;
}
