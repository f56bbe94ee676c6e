/* Cycle benchmark and processor-in-the-loop firmware for hsmc_simavr (see simavr_driver.c).
 *
 * HSMC_PIL_MODE 0 (benchmark): N_STEPS calls of hsmc_step, each between events 1 and 2, with
 * the state the driver supplies at event 3 before each call, h = HSMC_PERIOD_S.
 * HSMC_PIL_MODE 1 (fixed-rate loop): Timer1 in CTC mode ticks at HSMC_RATE_HZ; each tick reads
 * the sensors (event 3), steps (between events 1 and 2: the step's cycles in the closed loop),
 * writes u (event 4); a period whose work ends after the next tick counts an overrun.
 * With HSMC_ESTIMATOR (mode 1): the step's rates come from the generated estimator
 * (hsmc_estimator.h) on the angles read and the u last written, timed with the step. */
#include <avr/io.h>
#include <stdint.h>
#include "hsmc_controller.h"
#ifdef HSMC_ESTIMATOR
#include <math.h>
#include "hsmc_estimator.h"
#endif

#include "pil_events.h"

#ifndef HSMC_PIL_MODE
#define HSMC_PIL_MODE 0
#endif

static void read_y(hsmc_real y[4])
{
    uint8_t i;
    EVENT(3);
    for (i = 0; i < 4; i++) y[i] = (hsmc_real)hsmc_pil_y[i];
}

int main(void)
{
    hsmc_state st;
    hsmc_real y[4], u = 0;
    uint32_t n;
    int code;
    read_y(y);
    hsmc_init(&st, y);
#if HSMC_PIL_MODE == 1
    /* CTC on OCR1A, prescaler 8: F_CPU / 8 / rate counts per period (must fit 16 bits) */
    OCR1A = (uint16_t)(F_CPU / 8UL / (uint32_t)HSMC_PIL_RATE - 1UL);
    TCCR1A = 0;
    TCCR1B = (1 << WGM12) | (1 << CS11);
    for (n = 0; n < N_STEPS; n++) {
        while (!(TIFR1 & (1 << OCF1A))) {
        }
        TIFR1 = (1 << OCF1A); /* cleared by writing one */
        read_y(y);
        EVENT(1);
#ifdef HSMC_ESTIMATOR
        {
            float q[2];
            q[0] = (float)y[0];
            q[1] = (float)y[2];
            hsmc_estimate(q, (float)u, y); /* u: the input written last period */
        }
#endif
        code = hsmc_step(&st, y, HSMC_PERIOD_S, &u);
        EVENT(2);
        hsmc_pil_u = (float)u;
        hsmc_pil_code = (int16_t)code;
        /* the next tick came before this period's work ended: it did not fit its period */
        if (TIFR1 & (1 << OCF1A)) hsmc_pil_overruns++;
        EVENT(4);
    }
#else
    for (n = 0; n < N_STEPS; n++) {
        read_y(y);
        EVENT(1);
        code = hsmc_step(&st, y, HSMC_PERIOD_S, &u);
        EVENT(2);
        hsmc_pil_u = (float)u;
        hsmc_pil_code = (int16_t)code;
        EVENT(4);
    }
#endif
    EVENT(5);
    return 0;
}
