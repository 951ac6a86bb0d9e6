/*
 * SoftArm pressure controller: the reference firmware on an Arduino-compatible board.
 *
 * Three proportional pressure regulators driven by PWM (through an RC filter or
 * the regulator's 0-10 V input stage) and one normally-open vent valve per
 * chamber (or a common one) on digital pins. The protocol logic is the
 * portable core in src/ (a copy of, or a link to, firmware/core); this file is
 * the board's hardware interface only. See docs/firmware.md for porting to
 * another board and for checking a port on the bench.
 *
 * Edit the pins and the scaling below for your rig.
 */
#include <Arduino.h>

extern "C" {
#include "src/softarm_protocol.h"
}

/* -- board configuration ------------------------------------------------- */
static const uint8_t REGULATOR_PIN[SA_CHANNELS] = {9, 10, 11};  /* PWM outputs */
static const uint8_t VENT_PIN[SA_CHANNELS] = {4, 5, 6};         /* HIGH = vent valve open */
static const uint16_t REGULATOR_FULL_SCALE_MBAR = 6000;         /* regulator's span at full PWM */
static const uint16_t P_MAX_MBAR = 2500;                        /* announced in HELLO_REPLY */
static const uint16_t WATCHDOG_MS = 100;                        /* announced in HELLO_REPLY */
static const unsigned long BAUD = 115200;
static const uint8_t PWM_MAX = 255;                             /* analogWrite resolution */

/* -- hardware interface for the core ------------------------------------- */
static void board_set_pressure(void *ctx, uint8_t chamber, uint16_t mbar)
{
    (void)ctx;
    uint32_t duty = (uint32_t)mbar * PWM_MAX / REGULATOR_FULL_SCALE_MBAR;
    if (duty > PWM_MAX)
        duty = PWM_MAX;
    digitalWrite(VENT_PIN[chamber], mbar ? LOW : HIGH);
    analogWrite(REGULATOR_PIN[chamber], (int)duty);
}

static void board_vent(void *ctx)
{
    (void)ctx;
    for (uint8_t ch = 0; ch < SA_CHANNELS; ++ch) {
        analogWrite(REGULATOR_PIN[ch], 0);
        digitalWrite(VENT_PIN[ch], HIGH);
    }
}

static uint32_t board_millis(void *ctx)
{
    (void)ctx;
    return (uint32_t)millis();
}

static void board_write(void *ctx, const uint8_t *data, size_t length)
{
    (void)ctx;
    Serial.write(data, length);
}

static sa_device device;

void setup()
{
    for (uint8_t ch = 0; ch < SA_CHANNELS; ++ch) {
        pinMode(VENT_PIN[ch], OUTPUT);
        pinMode(REGULATOR_PIN[ch], OUTPUT);
    }
    sa_hal hal;
    hal.set_pressure = board_set_pressure;
    hal.vent = board_vent;
    hal.read_pressure = NULL; /* no pressure sensors on this board */
    hal.millis = board_millis;
    hal.write = board_write;
    hal.ctx = NULL;
    sa_init(&device, &hal, P_MAX_MBAR, WATCHDOG_MS); /* vents first */
    Serial.begin(BAUD);
}

void loop()
{
    uint8_t buffer[32];
    sa_poll(&device); /* the watchdog first, then what arrived */
    int available = Serial.available();
    if (available > 0) {
        size_t n = Serial.readBytes((char *)buffer, available < (int)sizeof buffer ? available : sizeof buffer);
        sa_receive(&device, buffer, n);
    }
}
