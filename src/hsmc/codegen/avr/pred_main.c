/* Firmware for hsmc_simavr (simavr_driver.c): the generated predictor step alone.
 *
 * Each of N_STEPS samples: event 3 reads the state (x1..x4) into hsmc_pil_y, a second
 * event 3 the input u (its first value); hsmc_predict_step runs between events 1 and 2
 * (its cycles); the four new x1..x4 go out one at a time through hsmc_pil_u, each with
 * event 4. Event 5: done. */
#include <avr/io.h>
#include <math.h>
#include <stdint.h>

#include "hsmc_predictor.h"

#include "pil_events.h"

int main(void)
{
    float x[4], u;
    uint32_t n;
    uint8_t i;
    for (n = 0; n < N_STEPS; n++) {
        EVENT(3);
        for (i = 0; i < 4; i++) x[i] = hsmc_pil_y[i];
        EVENT(3);
        u = hsmc_pil_y[0];
        EVENT(1);
        hsmc_predict_step(x, u);
        EVENT(2);
        for (i = 0; i < 4; i++) {
            hsmc_pil_u = x[i];
            EVENT(4);
        }
    }
    EVENT(5);
    return 0;
}
