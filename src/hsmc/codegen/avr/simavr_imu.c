/* hsmc_simavr_imu: run the quadrotor-stand sketch in simavr with its real sensor path: an
 * MPU-6050 on the TWI (I2C) bus, its registers served from the plant, and the four ESC
 * pulses read back. The plant lives in the caller (Python), over stdin/stdout.
 *
 * The IMU is a TWI slave at address 0x68 with a 128-byte register file: the sketch's
 * writes land in it (PWR_MGMT_1, SMPLRT_DIV, CONFIG, GYRO_CONFIG, ACCEL_CONFIG...), a read
 * returns the registers from the address written before it, auto-incrementing (the
 * MPU-6050's burst read); WHO_AM_I (0x75) reads 0x68. Every INTERVAL cycles the simulation
 * pauses and the driver prints
 *   "P <cycle> <ocr0> <ocr1> <ocr2> <ocr3> <reads>"
 * the four ESC compare registers (simavr 1.6 does not drive a timer's compare-output pin:
 * the pulse each pin carries is OCR + 1 ticks of the timer) and the number of burst reads
 * of ACCEL_XOUT_H served so far; it then reads one line "ax ay az gx gy gz" (the raw int16
 * values the plant gives) into ACCEL_XOUT_H..GYRO_ZOUT_L (0x3B-0x48, big-endian; the
 * temperature reads 0). The firmware's writes to GPIOR0 (the sketch built with
 * -DHSMC_TRACE) are printed as "M <cycle> <value>".
 * Usage: hsmc_simavr_imu ELF MCU FREQ MAX_CYCLES INTERVAL OCR0 OCR1 OCR2 OCR3
 * (data addresses of the four 16-bit compare registers). Exit status 3 when MAX_CYCLES
 * passed (the normal end: a sketch loops forever), 4 when the firmware crashed or stopped. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <simavr/avr_twi.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include "simavr_load.h"
#include <simavr/sim_io.h>
#include <simavr/sim_irq.h>

#define GPIOR0_ADDR 0x3E
#define MPU_ADDR 0x68

static uint8_t regs[128];
static uint8_t reg_ptr = 0;
static int selected = 0, index_in_msg = 0;
static unsigned long reads = 0;
static avr_irq_t *imu_irq;

static void on_twi(struct avr_irq_t *irq, uint32_t value, void *param)
{
    avr_twi_msg_irq_t v;
    (void)irq;
    (void)param;
    v.u.v = value;
    if (v.u.twi.msg & TWI_COND_STOP) selected = 0;
    if (v.u.twi.msg & TWI_COND_START) {
        selected = 0;
        index_in_msg = 0;
        if ((v.u.twi.addr >> 1) == MPU_ADDR) {
            selected = v.u.twi.addr;
            avr_raise_irq(imu_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, selected, 1));
        }
    }
    if (!selected) return;
    if (v.u.twi.msg & TWI_COND_WRITE) {
        avr_raise_irq(imu_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, selected, 1));
        if (index_in_msg == 0) {
            reg_ptr = v.u.twi.data & 0x7F; /* the register address */
            if (reg_ptr == 0x3B) reads++;
        } else {
            regs[reg_ptr & 0x7F] = v.u.twi.data;
            reg_ptr++;
        }
        index_in_msg++;
    }
    if (v.u.twi.msg & TWI_COND_READ) {
        avr_raise_irq(imu_irq + TWI_IRQ_INPUT,
                      avr_twi_irq_msg(TWI_COND_READ, selected, regs[reg_ptr & 0x7F]));
        reg_ptr++;
    }
}

static void on_mark(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    avr->data[addr] = v;
    printf("M %llu %u\n", (unsigned long long)avr->cycle, v);
}

static unsigned read_u16(avr_t *avr, unsigned long a)
{
    return (unsigned)(avr->data[a] | (avr->data[a + 1] << 8));
}

int main(int argc, char **argv)
{
    static const char *names[] = {"imu.twi.in", "imu.twi.out"};
    avr_t *avr;
    unsigned long long max_cycles, interval, next_pause;
    unsigned long ocr[4];
    int state, i;
    if (argc != 10) {
        fprintf(stderr, "usage: %s ELF MCU FREQ MAX_CYCLES INTERVAL OCR0 OCR1 OCR2 OCR3\n",
                argv[0]);
        return 2;
    }
    avr = hsmc_load("hsmc_simavr_imu", argv[1], argv[2], argv[3]);
    if (!avr) return 2;
    max_cycles = strtoull(argv[4], NULL, 10);
    interval = strtoull(argv[5], NULL, 10);
    for (i = 0; i < 4; i++) ocr[i] = strtoul(argv[6 + i], NULL, 0);
    avr->log = 0;
    memset(regs, 0, sizeof regs);
    regs[0x75] = MPU_ADDR; /* WHO_AM_I */
    regs[0x6B] = 0x40;     /* PWR_MGMT_1 at reset: asleep */
    imu_irq = avr_alloc_irq(&avr->irq_pool, 0, 2, names);
    avr_irq_register_notify(imu_irq + TWI_IRQ_OUTPUT, on_twi, NULL);
    avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                    imu_irq + TWI_IRQ_OUTPUT);
    avr_connect_irq(imu_irq + TWI_IRQ_INPUT,
                    avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
    avr_register_io_write(avr, GPIOR0_ADDR, on_mark, NULL);
    next_pause = interval;
    for (;;) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) return 4;
        if (avr->cycle >= next_pause) {
            int raw[6];
            printf("P %llu %u %u %u %u %lu\n", (unsigned long long)avr->cycle,
                   read_u16(avr, ocr[0]), read_u16(avr, ocr[1]), read_u16(avr, ocr[2]),
                   read_u16(avr, ocr[3]), reads);
            fflush(stdout);
            if (scanf("%d %d %d %d %d %d", &raw[0], &raw[1], &raw[2], &raw[3], &raw[4],
                      &raw[5]) != 6) {
                fprintf(stderr, "hsmc_simavr_imu: expected 6 raw values on stdin\n");
                return 2;
            }
            for (i = 0; i < 6; i++) {
                const int a = i < 3 ? 0x3B + 2 * i : 0x43 + 2 * (i - 3);
                const uint16_t r = (uint16_t)(int16_t)raw[i];
                regs[a] = (uint8_t)(r >> 8);
                regs[a + 1] = (uint8_t)(r & 0xFF);
            }
            next_pause += interval;
        }
        if (avr->cycle > max_cycles) {
            fflush(stdout);
            return 3;
        }
    }
}
