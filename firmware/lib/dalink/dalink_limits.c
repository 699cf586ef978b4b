/* Sampling period and the rate x oversampling limits (derivation in docs/firmware.md). */
#include "dalink.h"

uint32_t da_period_ticks(uint16_t rate_hz) {
    if (rate_hz == 0) {
        return 0;
    }
    return (DA_TICK_HZ + rate_hz / 2u) / rate_hz;
}

uint32_t da_period_us(uint16_t rate_hz) {
    return da_period_ticks(rate_hz) * (1000000ul / DA_TICK_HZ);
}

/* 6 x factor conversions of 13 ADC clocks at 250 kHz (52 us each) must take at most about
 * 62 % of the period, which leaves the main loop and the UART time to send the sample. */
uint16_t da_max_rate_hz(uint8_t oversampling) {
    switch (oversampling) {
    case 1:
        return DA_MAX_RATE_X1_HZ;
    case 4:
        return DA_MAX_RATE_X4_HZ;
    case 16:
        return DA_MAX_RATE_X16_HZ;
    default:
        return 0;
    }
}

uint8_t da_adc_bits(uint8_t oversampling) {
    return oversampling >= 16  ? DA_ADC_BITS_X16
           : oversampling >= 4 ? DA_ADC_BITS_X4
                               : DA_ADC_BITS_X1;
}
