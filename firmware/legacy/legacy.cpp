/* The original TaISLab DAQ's timing, rebuilt for the benchmark (docs/sources.md): a
 * millis() busy-wait loop at 100 Hz, blocking analogRead, calibration compiled in, one CSV
 * line of six angles in degrees at 250000 baud, no framing, checksum or sequence number.
 * Not shipped: it exists so tests/bench/firmware_bench.py can time it in the same harness. */
#include <Arduino.h>

static const uint8_t kPins[6] = {A6, A4, A5, A0, A2, A1};
static const int kCountsAtMin[6] = {444, 83, 176, 537, 180, 335};
static const int kCountsAtMax[6] = {795, 452, 893, 175, 874, 652};
static const float kDegAtMin[6] = {0, 0, 0, 0, -90, -45};
static const float kDegAtMax[6] = {90, 90, 180, 90, 90, 45};
static const unsigned long kPeriodMs = 10;

void setup() {
    Serial.begin(250000);
}

void loop() {
    static unsigned long last_ms = 0;
    while (millis() - last_ms < kPeriodMs) {
    }
    last_ms = millis();
    for (uint8_t j = 0; j < 6; j++) {
        int counts = analogRead(kPins[j]);
        float deg = kDegAtMin[j] + (float)(counts - kCountsAtMin[j]) *
                                       (kDegAtMax[j] - kDegAtMin[j]) /
                                       (float)(kCountsAtMax[j] - kCountsAtMin[j]);
        Serial.print(deg);
        Serial.print(j < 5 ? ',' : '\n');
    }
}
