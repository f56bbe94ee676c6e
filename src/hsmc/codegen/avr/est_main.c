/* Firmware for hsmc_simavr (simavr_driver.c): the generated estimator alone, sample by sample.
 *
 * Each of N_STEPS samples: event 3 reads (q1, u_prev, q3, unused) from the driver into
 * hsmc_pil_y; hsmc_estimate runs between events 1 and 2 (its cycles); the four outputs
 * x1..x4 go out one at a time through hsmc_pil_u, each with event 4. Event 5: done. */
#include <avr/io.h>
#include <math.h>
#include <stdint.h>

typedef float hsmc_real;
#include "hsmc_estimator.h"

#include "pil_events.h"

int main(void)
{
    float q[2], u;
    hsmc_real y[4];
    uint32_t n;
    uint8_t i;
    for (n = 0; n < N_STEPS; n++) {
        EVENT(3);
        q[0] = hsmc_pil_y[0];
        u = hsmc_pil_y[1];
        q[1] = hsmc_pil_y[2];
        EVENT(1);
        hsmc_estimate(q, u, y);
        EVENT(2);
        for (i = 0; i < 4; i++) {
            hsmc_pil_u = (float)y[i];
            EVENT(4);
        }
    }
    EVENT(5);
    return 0;
}
