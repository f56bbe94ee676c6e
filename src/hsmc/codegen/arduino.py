"""The Arduino sketch for the paper's board (Arduino Mega 2560): a complete fixed-rate loop.

- **The quadrotor stand** has its own sketch (:func:`stand_sketch`): an MPU-6050 over I2C
  with ``Wire``, a complementary filter, four ESCs with the paper's mixing u1 = u2 = u.
- **Sensors** (pendubot, Furuta): two quadrature encoders read on interrupts (channel A of
  each on an external-interrupt pin, channel B on a plain input; x2 decoding: every edge of
  A), velocities from the difference of two counts over the measured period.
- **Actuator**: one PWM pin (duty ``|u| / U_FULL`` of 255) and one direction pin, for an
  H-bridge driver such as the L298N or a Pololu VNH5019; pins and ``U_FULL`` (the torque at
  full duty) are set at generation.
- **Loop**: ``micros()``-timed at ``HSMC_RATE_HZ``; a period whose work (read, estimate,
  step, write) does not finish within the period counts an overrun (``overruns``, printed
  only once the loop has stopped, never inside it). With ``delay_periods = n`` (a board's
  ``delay_s``) each command is queued and written at the n-th tick after its read, right
  before that tick's read: a delay of exactly n periods, as the simulator applies it.
- **Estimator seam**: ``estimate(q, dt, y)`` turns the measured angles into the state the
  law takes: the backward difference of two readings, or (``hsmc codegen --board``,
  :mod:`hsmc.codegen.board_sketch`) the board's estimator, its C traced from the
  simulator's (:mod:`hsmc.codegen.estimators_c`), fed the input last sent.
- ``-DHSMC_TRACE``: GPIOR0 marks around each period's work (1, 2) and at a safe stop
  (16 + code), for the simulator (:func:`hsmc.codegen.avr.pins_in_the_loop`).
- **Safe stop**: on any code other than ``HSMC_OK`` the driver gets duty 0 and the loop
  stops; nothing but 0 or a finite clamped duty is ever written.
- ``-DHSMC_PIL``: sensors and actuator through the simavr driver's events instead
  (:mod:`hsmc.codegen.avr`), for the processor-in-the-loop run of this very loop.
"""

from __future__ import annotations

from dataclasses import dataclass

from .c99 import HEADER


@dataclass(frozen=True)
class Pins:
    """The wiring the sketch is generated for (Arduino Mega pin numbers).

    ``enc1_a``, ``enc2_a`` must be external-interrupt pins (2, 3, 18, 19, 20, 21 on the Mega);
    ``pwm`` a PWM pin; ``counts_per_rev`` the encoders' lines per revolution (x2 decoding
    gives twice as many counts); ``u_full`` the torque [N m] at full duty.
    """

    enc1_a: int = 2
    enc1_b: int = 4
    enc2_a: int = 3
    enc2_b: int = 5
    pwm: int = 9
    direction: int = 8
    counts_per_rev: int = 1024
    u_full: float = 3.0


def sketch(
    gen,
    name: str,
    pins: Pins = Pins(),
    estimator: str | None = None,
    delay_periods: int = 0,
    predictor: str | None = None,
) -> str:
    """Text of ``name.ino`` for the generated controller ``gen`` (a ``GeneratedC``): the
    stand sketch (:func:`stand_sketch`) for the quadrotor stand, else the encoder sketch.

    ``estimator``: the C of an estimator (:func:`hsmc.codegen.estimators_c.estimator_source`)
    the seam calls with the input applied over the period just ended; None: the backward
    difference of two readings over the measured period.

    ``delay_periods``: 0, the command is written as soon as it is computed (the delay from
    read to write is however long the work takes); n >= 1, the command computed from the
    sensors read at one tick is written at the n-th tick after it, right before that tick's
    read: a computational delay of exactly n periods whatever the work takes while it fits
    in a period (a board's ``delay_s``, which the simulator applies the same way).

    ``predictor``: the C of the predictor's step (:func:`hsmc.codegen.predictor_c.
    predictor_source` at the sketch's period), or None. With it (and ``delay_periods`` >= 1)
    the estimate read at a tick is carried over the delay before the law sees it, one step
    per period with the command the driver applies over that period (the one just sent,
    then the queued ones in the order they will be sent): the simulator's predictor
    (``hsmc.sim.closed_loop``: ``model_step`` with the inputs sent since)."""
    if gen.system == "quadrotor-stand":
        if estimator is not None:
            raise ValueError("the stand sketch has its own estimator (the complementary filter)")
        if delay_periods or predictor is not None:
            raise ValueError("the stand sketch writes as it computes (delay_periods = 0)")
        return stand_sketch(gen, name)
    if not (isinstance(delay_periods, int) and 0 <= delay_periods <= 255):
        raise ValueError(f"delay_periods must be an integer in 0..255, got {delay_periods!r}")
    if predictor is not None and delay_periods == 0:
        raise ValueError("the predictor carries the estimate over a delay: delay_periods >= 1")
    period_us = sketch_period_us(gen.rate_hz)
    if not pins.u_full > 0:
        raise ValueError(f"u_full must be > 0, got {pins.u_full}")
    what = f"{gen.controller} for {gen.system}"
    counts = 2 * pins.counts_per_rev
    seam, record_u = _seam(counts, estimator, delay_periods)
    queue, work, pil_send, send = _timing(delay_periods, estimator is not None, predictor)
    # with a board's estimator the duty is the nearest step, as the simulator's resolution
    # (hsmc.sim quantizes the command to the nearest of its pwm_steps); without, truncated
    duty_expr = "(int)d" if estimator is None else "(int)(d + 0.5F)"
    return f"""/* {name}.ino: hsmc controller ({what}) at {gen.rate_hz:g} Hz, Arduino Mega 2560.
 * Generated by `hsmc codegen`; {HEADER} and hsmc_controller.c must sit beside this file
 * (the folder must be named {name}, as the Arduino IDE requires).
 *
 * Units: angles in rad, rates in rad/s, as OFFSETS from the equilibrium the controller
 * stabilizes: start the board with the links held at the equilibrium (the encoders count
 * from there). u is the model's input [N m]; the driver gets duty |u| / U_FULL.
 * On any code but HSMC_OK the motor gets duty 0 and the loop stops (docs/hardware.md).
 */
extern "C" {{
#include "{HEADER}"
}}

static const unsigned long PERIOD_US = {period_us}UL; /* 1 / HSMC_RATE_HZ */
static const float RAD_PER_COUNT = 6.283185307F / {counts}.0F; /* {pins.counts_per_rev} lines, x2 */
static const float U_FULL = {pins.u_full!r}F; /* torque [N m] at duty 255 */
static const int PIN_ENC1_A = {pins.enc1_a}, PIN_ENC1_B = {pins.enc1_b};
static const int PIN_ENC2_A = {pins.enc2_a}, PIN_ENC2_B = {pins.enc2_b};
static const int PIN_PWM = {pins.pwm}, PIN_DIR = {pins.direction};

/* -DHSMC_TRACE: GPIOR0 marks for the simulator (one `out` instruction each): 1 when a
 * period's work starts, 2 when it ends, 16 + code at a safe stop */
#ifdef HSMC_TRACE
#define HSMC_MARK(c) (GPIOR0 = (c))
#else
#define HSMC_MARK(c) ((void)0)
#endif

static hsmc_state state;
static unsigned long next_us, last_us;
static unsigned int overruns = 0;
static int stop_code = HSMC_OK;
{queue}
#ifdef HSMC_PIL
/* processor in the loop (simavr): the driver fills hsmc_pil_y and reads hsmc_pil_u */
volatile float hsmc_pil_y[4];
volatile float hsmc_pil_u;
volatile int hsmc_pil_code;
volatile unsigned int hsmc_pil_overruns;
static void readSensors(hsmc_real y[4], float dt)
{{
    (void)dt;
    GPIOR0 = 3;
    for (int i = 0; i < 4; i++) y[i] = hsmc_pil_y[i];
}}
static void writeDuty(float u, int code)
{{
    hsmc_pil_u = u;
    hsmc_pil_code = code;
    hsmc_pil_overruns = overruns;
    GPIOR0 = 4;
}}{pil_send}
#else
static float last_q1 = 0, last_q2 = 0;
static volatile long count1 = 0, count2 = 0;
/* x2 decoding: every edge of channel A; B gives the direction */
static void isrEnc1()
{{
    count1 += digitalRead(PIN_ENC1_A) == digitalRead(PIN_ENC1_B) ? -1 : 1;
}}
static void isrEnc2()
{{
    count2 += digitalRead(PIN_ENC2_A) == digitalRead(PIN_ENC2_B) ? -1 : 1;
}}

/* the two angles [rad] from the encoder counts (pendubot: q1 offset, q2) */
static void readEncoders(float q[2])
{{
    long c1, c2;
    noInterrupts();
    c1 = count1;
    c2 = count2;
    interrupts();
    q[0] = c1 * RAD_PER_COUNT;
    q[1] = c2 * RAD_PER_COUNT;
}}

{seam}
/* y = (x1, x2, x3, x4): pendubot x1 = q1 offset, x3 = q2 (see docs/hardware.md for the
 * quadrotor stand: roll, roll rate, pitch, pitch rate from the IMU instead) */
static void readSensors(hsmc_real y[4], float dt)
{{
    float q[2];
    readEncoders(q);
    estimate(q, dt, y);
}}

/* the driver: duty |u| / U_FULL of 255 on PIN_PWM, sign on PIN_DIR; u is finite here
 * (hsmc_step returned HSMC_OK) and already within HSMC_U_MAX when one was generated */
static int dutyOf(float u, int code)
{{
    int duty = 0;
    if (code == HSMC_OK && u == u) {{
        float d = (u < 0 ? -u : u) / U_FULL * 255.0F;
        duty = d >= 255.0F ? 255 : {duty_expr};
    }}
    return duty;
}}
static void writeDuty(float u, int code)
{{
    const int duty = dutyOf(u, code);
    digitalWrite(PIN_DIR, u < 0 ? LOW : HIGH);
    analogWrite(PIN_PWM, duty);{record_u}
}}{send}
#endif

void setup()
{{
    hsmc_real y[4];
    Serial.begin(115200);
#ifndef HSMC_PIL
    pinMode(PIN_ENC1_A, INPUT_PULLUP);
    pinMode(PIN_ENC1_B, INPUT_PULLUP);
    pinMode(PIN_ENC2_A, INPUT_PULLUP);
    pinMode(PIN_ENC2_B, INPUT_PULLUP);
    pinMode(PIN_PWM, OUTPUT);
    pinMode(PIN_DIR, OUTPUT);
    analogWrite(PIN_PWM, 0);
    attachInterrupt(digitalPinToInterrupt(PIN_ENC1_A), isrEnc1, CHANGE);
    attachInterrupt(digitalPinToInterrupt(PIN_ENC2_A), isrEnc2, CHANGE);
#endif
    readSensors(y, 0);
    hsmc_init(&state, y); /* x1d(0) = x1(0), x1d'(0) = x2(0) */
    last_us = micros();
    next_us = last_us + PERIOD_US;
}}

void loop()
{{
    hsmc_real y[4], u;
    unsigned long now;
{_loop_head("the motor has duty 0")}
{work}
    /* an overrun: this period's work did not finish within the period */
    if ((long)(micros() - due) > 0) overruns++;
}}
"""


def _loop_head(stopped: str) -> str:
    """The C at the top of a sketch's ``loop()``, shared by the encoder and the stand
    sketches: after a safe stop (``stopped``: what the actuators are then) say why once a
    second; else wait for the period's tick, count a whole period late, mark the work's
    start and measure the actual period ``dt``."""
    return f"""    if (stop_code != HSMC_OK) {{
        /* stopped: {stopped}; say why once a second, outside the control loop */
        static unsigned long said = 0;
        if (millis() - said > 1000UL) {{
            said = millis();
            Serial.print("hsmc: stopped, code ");
            Serial.print(stop_code);
            Serial.print(", overruns ");
            Serial.println(overruns);
        }}
        return;
    }}
    now = micros();
    if ((long)(now - next_us) < 0) return; /* wait for the next period */
    const unsigned long due = next_us + PERIOD_US; /* this period's work must end by then */
    next_us = due;
    if ((long)(now - next_us) >= 0) next_us = now + PERIOD_US; /* a whole period late */
    HSMC_MARK(1);
    const float dt = (now - last_us) * 1e-6F; /* the actual period, so x1d integrates real time */
    last_us = now;"""


def _timing(
    delay_periods: int, estimator: bool, predictor: str | None = None
) -> tuple[str, str, str, str]:
    """The C of the command's timing: the queue of commands (none when written as
    computed) and the predictor over it, the loop's work from the period's tick on, and the
    queue's two functions for the simavr driver's events (``HSMC_PIL``) and for the pins."""
    stop = """    if (code != HSMC_OK) {
        writeDuty(0.0F, code); /* safe stop: duty 0, nothing else */
        stop_code = code;
        HSMC_MARK(16 + code);
        return;
    }"""
    if delay_periods == 0:
        work = f"""    readSensors(y, dt);
    const int code = hsmc_step(&state, y, dt, &u);
{stop}
    writeDuty(u, code);
    HSMC_MARK(2);"""
        return "", work, "", ""
    n = delay_periods
    queue = f"""
/* THE COMMAND'S TIMING: the command computed from the sensors read at one tick is written
 * {n} tick(s) later, right before that tick's read, so the delay from read to write is
 * exactly {n} period(s) (the board's delay_s) whatever the work takes, as long as it fits
 * in a period. The queue holds each command's duty and direction, worked out
 * when it was computed, so that the write at the tick is two pin writes. */
#define HSMC_DELAY_PERIODS {n}
#ifndef HSMC_PIL
static int queued_duty[HSMC_DELAY_PERIODS];
static unsigned char queued_dir[HSMC_DELAY_PERIODS];
#endif
static float queued_u[HSMC_DELAY_PERIODS]; /* what each queued command sends [N m] */
static unsigned char queue_head = 0;
static float sent_u = 0; /* the input the driver is applying [N m] */
{_LAST_U if estimator else ""}{_predict(predictor)}"""
    predict_call = "\n    predict(y); /* over the delay */" if predictor else ""
    work = f"""    /* the tick: the queued command from {n} period(s) ago to the driver, then the
     * sensors; the estimator gets the input applied over the period just ended */
{"    last_u = sent_u;" if estimator else ""}
    sendQueued(queue_head);
    readSensors(y, dt);{predict_call}
    const int code = hsmc_step(&state, y, dt, &u);
{stop}
    queueCommand(queue_head, u);
    queue_head = (unsigned char)((queue_head + 1) % HSMC_DELAY_PERIODS);
    HSMC_MARK(2);"""
    pil_send = """
static void sendQueued(unsigned char i)
{
    writeDuty(queued_u[i], HSMC_OK);
    sent_u = queued_u[i];
}
static void queueCommand(unsigned char i, float u) { queued_u[i] = u; }"""
    send = """
/* the queued command to the pins: the direction, then the duty */
static void sendQueued(unsigned char i)
{
    digitalWrite(PIN_DIR, queued_dir[i] ? HIGH : LOW);
    analogWrite(PIN_PWM, queued_duty[i]);
    sent_u = queued_u[i];
}
/* the command u, its duty and direction worked out now, for the pins later */
static void queueCommand(unsigned char i, float u)
{
    const int duty = dutyOf(u, HSMC_OK);
    queued_duty[i] = duty;
    queued_dir[i] = u < 0 ? 0 : 1;
    queued_u[i] = (u < 0 ? -U_FULL : U_FULL) * duty / 255.0F;
}"""
    return queue, work, pil_send, send


def _predict(predictor: str | None) -> str:
    """The predictor's step and ``predict(y)``, which carries the estimate over the queue."""
    if predictor is None:
        return ""
    return f"""
/* THE PREDICTOR: the estimate read at this tick carried over the delay on the controller's
 * model, one step a period with the command applied over it: the one just sent, then the
 * queued ones in the order they go out (hsmc.sim.closed_loop's predictor) */
{predictor}
static void predict(hsmc_real y[4])
{{
    float x[4] = {{(float)y[0], (float)y[1], (float)y[2], (float)y[3]}};
    hsmc_predict_step(x, sent_u);
    for (unsigned char j = 1; j < HSMC_DELAY_PERIODS; j++)
        hsmc_predict_step(x, queued_u[(queue_head + j) % HSMC_DELAY_PERIODS]);
    for (int i = 0; i < 4; i++) y[i] = (hsmc_real)x[i];
}}
"""


_LAST_U = """/* the input the driver applied over the period just ended [N m] (the observer's) */
static float last_u = 0;
"""


def _seam(counts: int, estimator: str | None, delay_periods: int = 0) -> tuple[str, str]:
    """The estimator seam's C and what ``writeDuty`` adds to record the input sent (nothing
    with a queue of commands: the loop records what the queue sends)."""
    if estimator is None:
        return (
            f"""\
/* THE ESTIMATOR SEAM: y = (x1, x2, x3, x4) from the measured angles q and the measured
 * period dt [s]. Today the rates are the backward difference of two readings (what
 * `hsmc simulate --velocity difference --counts-per-rev {counts}` simulates); a filter or
 * an observer replaces this one function (it may keep its own state here). */
static void estimate(const float q[2], float dt, hsmc_real y[4])
{{
    y[0] = q[0];
    y[1] = dt > 0 ? (q[0] - last_q1) / dt : 0;
    y[2] = q[1];
    y[3] = dt > 0 ? (q[1] - last_q2) / dt : 0;
    last_q1 = q[0];
    last_q2 = q[1];
}}
""",
            "",
        )
    return (
        f"""{"" if delay_periods else _LAST_U}{estimator}
/* THE ESTIMATOR SEAM: y = (x1, x2, x3, x4) from the measured angles q, by the board's
 * estimator (above, generated from hsmc's simulator at the nominal period: what
 * `hsmc simulate --board` simulates); dt is not used by it. */
static void estimate(const float q[2], float dt, hsmc_real y[4])
{{
    (void)dt;
    (void)last_q1, (void)last_q2;
    hsmc_estimate(q, last_u, y);
}}
""",
        ""
        if delay_periods
        else "\n    last_u = (u < 0 ? -U_FULL : U_FULL) * duty / 255.0F; /* what was sent */",
    )


@dataclass(frozen=True)
class Stand:
    """The quadrotor stand's hardware the stand sketch is generated for (Arduino Mega).

    The IMU: an MPU-6050 on the I2C bus (SDA 20, SCL 21) at address ``imu_addr``, x toward
    the front motor, y toward the left one, z up. The motors: four ESCs on ``esc_pins``
    (front, back, left, right: 5, 2, 3 on Timer3's OC3A/B/C and 6 on Timer4's OC4A), pulses
    of 1000-2000 us at ``esc_hz``; thrust taken as linear in the pulse, 0 to ``t_max`` [N]
    per motor, ``t_base`` [N] each at u = 0; ``arm`` [m] from the pivot to each motor.
    ``arm_ms``: the ESCs are held at 1000 us (motors off) for this long at power-up (their
    arming). ``filter_tau`` [s]: the complementary filter's time constant.
    """

    imu_addr: int = 0x68
    esc_pins: tuple = (5, 2, 3, 6)
    esc_hz: float = 400.0
    t_max: float = 8.0
    t_base: float = 4.0
    arm: float = 0.225
    arm_ms: int = 2000
    filter_tau: float = 0.5


#: Sketch-level stop codes of the stand sketch, beyond the controller's (printed like them).
STAND_CODES = {"IMU_ABSENT": 100, "IMU_READ": 101}


def sketch_period_us(rate_hz: float) -> int:
    """The sketch's period in whole microseconds (it waits on ``micros()``), at least 1."""
    period_us = int(round(1e6 / rate_hz))
    if period_us < 1:
        raise ValueError(
            f"rate {rate_hz:g} Hz: a sketch's period is a whole number of microseconds "
            f"(micros()), at least 1 us; give a rate of at most 2e6 Hz"
        )
    return period_us


def stand_sketch(gen, name: str, stand: Stand = Stand()) -> str:
    """Text of ``name.ino`` for the quadrotor stand: the IMU over I2C (``Wire``), a
    complementary filter, four ESCs with the paper's mixing u1 = u2 = u."""
    period_us = sketch_period_us(gen.rate_hz)
    if tuple(stand.esc_pins) != (5, 2, 3, 6):
        raise ValueError(f"esc_pins: the stand sketch drives 5, 2, 3, 6; got {stand.esc_pins}")
    if not (50.0 <= stand.esc_hz <= 490.0):
        raise ValueError(f"esc_hz must be within 50-490 Hz (pulses up to 2 ms), got {stand.esc_hz}")
    if not (0 < stand.t_base < stand.t_max and stand.arm > 0 and stand.filter_tau > 0):
        raise ValueError(
            "need 0 < t_base < t_max, arm > 0, filter_tau > 0; got "
            f"{stand.t_base}, {stand.t_max}, {stand.arm}, {stand.filter_tau}"
        )
    top = int(round(2e6 / stand.esc_hz)) - 1  # Timer3/4 ticks of 0.5 us per ESC period
    alpha = stand.filter_tau / (stand.filter_tau + 1.0 / gen.rate_hz)
    what = f"{gen.controller} for {gen.system}"
    absent, bad = STAND_CODES["IMU_ABSENT"], STAND_CODES["IMU_READ"]
    return f"""/* {name}.ino: hsmc controller ({what}) at {gen.rate_hz:g} Hz, Arduino Mega 2560,
 * the quadrotor stand. Generated by `hsmc codegen`; {HEADER} and hsmc_controller.c must sit
 * beside this file (the folder must be named {name}, as the Arduino IDE requires).
 *
 * Sensors: an MPU-6050 on I2C (Wire: SDA 20, SCL 21, 400 kHz), address 0x{stand.imu_addr:02X};
 * mounted with x toward the front motor, y toward the left one, z up. Register set-up:
 *   PWR_MGMT_1   (0x6B) = 0x01  awake, clock from the X gyro's PLL
 *   SMPLRT_DIV   (0x19) = 0x00  sample rate = 1 kHz / (1 + 0) (with the DLPF on)
 *   CONFIG       (0x1A) = 0x01  DLPF_CFG 1: accel 184 Hz, gyro 188 Hz bandwidth (~2 ms)
 *   GYRO_CONFIG  (0x1B) = 0x08  +-500 deg/s, 65.5 LSB per deg/s
 *   ACCEL_CONFIG (0x1C) = 0x00  +-2 g, 16384 LSB per g
 * read by fixed-rate polling: each period reads the 14 bytes from ACCEL_XOUT_H (0x3B) on,
 * fresher than one period (the IMU samples at 1 kHz); WHO_AM_I (0x75) must read 0x68.
 * Attitude: a complementary filter (time constant {stand.filter_tau:g} s) of the gyro rates
 * and the accelerometer's gravity direction: y = (roll, roll rate, pitch, pitch rate) in
 * rad, rad/s. Motors: four ESCs, pulses of 1000 us (off) to 2000 us (full) at
 * {stand.esc_hz:g} Hz from Timer3 (pins 5, 2, 3: front, back, left) and Timer4 (pin 6:
 * right); the paper's mixing u1 = u2 = u: the
 * roll torque (left - right) and the pitch torque (front - back) are both u [N m], thrust
 * linear in the pulse up to T_MAX_N per motor, T_BASE_N each at u = 0.
 * On any code but HSMC_OK the ESCs get 1000 us (motors off) and the loop stops; the code is
 * printed once a second (100: no IMU at power-up, 101: an IMU read failed).
 */
#include <Wire.h>
extern "C" {{
#include "{HEADER}"
}}

static const unsigned long PERIOD_US = {period_us}UL; /* 1 / HSMC_RATE_HZ */
static const uint8_t MPU_ADDR = 0x{stand.imu_addr:02X};
static const float GYRO_RAD_PER_LSB = 0.017453292519943F / 65.5F;
static const float ALPHA = {alpha!r}F; /* tau / (tau + period) */
static const float ARM_M = {stand.arm!r}F, T_MAX_N = {stand.t_max!r}F, T_BASE_N = {stand.t_base!r}F;
static const unsigned long ESC_ARM_MS = {int(stand.arm_ms)}UL;
static const uint16_t ESC_TOP = {top}; /* 0.5 us ticks per ESC period */

/* -DHSMC_TRACE: GPIOR0 marks for the simulator (one `out` instruction each): 1 when a
 * period's work starts, 2 when it ends, 16 + code at a safe stop */
#ifdef HSMC_TRACE
#define HSMC_MARK(c) (GPIOR0 = (c))
#else
#define HSMC_MARK(c) ((void)0)
#endif

static hsmc_state state;
static unsigned long next_us, last_us;
static unsigned int overruns = 0;
static int stop_code = HSMC_OK;
static float roll = 0, pitch = 0; /* the filter's attitude [rad] */

static bool mpuWrite(uint8_t reg, uint8_t value)
{{
    Wire.beginTransmission(MPU_ADDR);
    Wire.write(reg);
    Wire.write(value);
    return Wire.endTransmission() == 0;
}}

static bool mpuSetup()
{{
    Wire.beginTransmission(MPU_ADDR);
    Wire.write((uint8_t)0x75); /* WHO_AM_I */
    if (Wire.endTransmission(false) != 0) return false;
    if (Wire.requestFrom(MPU_ADDR, (uint8_t)1) != 1 || Wire.read() != 0x68) return false;
    return mpuWrite(0x6B, 0x01) && mpuWrite(0x19, 0x00) && mpuWrite(0x1A, 0x01) &&
           mpuWrite(0x1B, 0x08) && mpuWrite(0x1C, 0x00);
}}

/* acc in g, gyro in rad/s (body axes) from one 14-byte burst read */
static bool mpuRead(float acc[3], float gyro[3])
{{
    int16_t raw[7];
    Wire.beginTransmission(MPU_ADDR);
    Wire.write((uint8_t)0x3B); /* ACCEL_XOUT_H */
    if (Wire.endTransmission(false) != 0) return false;
    if (Wire.requestFrom(MPU_ADDR, (uint8_t)14) != 14) return false;
    for (int i = 0; i < 7; i++) {{
        const uint8_t hi = Wire.read(), lo = Wire.read();
        raw[i] = (int16_t)((hi << 8) | lo);
    }}
    for (int i = 0; i < 3; i++) {{
        acc[i] = raw[i] * (1.0F / 16384.0F);
        gyro[i] = raw[4 + i] * GYRO_RAD_PER_LSB;
    }}
    return true;
}}

static float rollFromAcc(const float acc[3]) {{ return atan2(acc[1], acc[2]); }}
static float pitchFromAcc(const float acc[3])
{{
    return atan2(-acc[0], sqrt(acc[1] * acc[1] + acc[2] * acc[2]));
}}

/* THE ESTIMATOR SEAM: y = (roll, roll rate, pitch, pitch rate) from the IMU over the measured
 * period dt [s]. Today a complementary filter: the Euler rates from the body rates, integrated,
 * pulled toward the accelerometer's attitude with weight 1 - ALPHA; a Kalman filter replaces
 * this one function (it may keep its own state here). */
static void estimate(const float acc[3], const float gyro[3], float dt, hsmc_real y[4])
{{
    const float sr = sin(roll), cr = cos(roll), tp = tan(pitch);
    const float roll_rate = gyro[0] + (gyro[1] * sr + gyro[2] * cr) * tp;
    const float pitch_rate = gyro[1] * cr - gyro[2] * sr;
    roll = ALPHA * (roll + roll_rate * dt) + (1.0F - ALPHA) * rollFromAcc(acc);
    pitch = ALPHA * (pitch + pitch_rate * dt) + (1.0F - ALPHA) * pitchFromAcc(acc);
    y[0] = roll;
    y[1] = roll_rate;
    y[2] = pitch;
    y[3] = pitch_rate;
}}

/* 0.5 us ticks of a pulse of `us` microseconds, within 1000..2000 us */
static uint16_t escTicks(float us)
{{
    if (!(us >= 1000.0F)) us = 1000.0F; /* NaN too: motors off */
    if (us > 2000.0F) us = 2000.0F;
    return (uint16_t)(2.0F * us + 0.5F) - 1;
}}

static void escWrite(float front, float back, float left, float right)
{{
    OCR3A = escTicks(front);
    OCR3B = escTicks(back);
    OCR3C = escTicks(left);
    OCR4A = escTicks(right);
}}

static void escSetup()
{{
    pinMode(5, OUTPUT);
    pinMode(2, OUTPUT);
    pinMode(3, OUTPUT);
    pinMode(6, OUTPUT);
    /* fast PWM with TOP = ICRn, non-inverting outputs, prescaler 8: 0.5 us ticks */
    TCCR3A = _BV(COM3A1) | _BV(COM3B1) | _BV(COM3C1) | _BV(WGM31);
    TCCR3B = _BV(WGM33) | _BV(WGM32) | _BV(CS31);
    ICR3 = ESC_TOP;
    TCCR4A = _BV(COM4A1) | _BV(WGM41);
    TCCR4B = _BV(WGM43) | _BV(WGM42) | _BV(CS41);
    ICR4 = ESC_TOP;
    escWrite(1000.0F, 1000.0F, 1000.0F, 1000.0F);
}}

/* the paper's mixing u1 = u2 = u: roll torque ARM (T_left - T_right) = u and pitch torque
 * ARM (T_front - T_back) = u, each pair about T_BASE_N; thrust linear in the pulse */
static void writeMotors(float u, int code)
{{
    if (code != HSMC_OK || u != u) {{
        escWrite(1000.0F, 1000.0F, 1000.0F, 1000.0F); /* motors off */
        return;
    }}
    const float d = u / (2.0F * ARM_M);
    const float us_per_n = 1000.0F / T_MAX_N;
    const float plus = 1000.0F + (T_BASE_N + d) * us_per_n;
    const float minus = 1000.0F + (T_BASE_N - d) * us_per_n;
    escWrite(plus, minus, plus, minus);
}}

static void stop(int code)
{{
    writeMotors(0.0F, code);
    stop_code = code;
    HSMC_MARK(16 + (code & 0x7F));
}}

void setup()
{{
    float acc[3], gyro[3];
    hsmc_real y[4];
    Serial.begin(115200);
    escSetup();
    Wire.begin();
    Wire.setClock(400000UL);
    if (!mpuSetup()) {{
        stop({absent});
        return;
    }}
    delay(ESC_ARM_MS); /* the ESCs arm on 1000 us */
    if (!mpuRead(acc, gyro)) {{
        stop({bad});
        return;
    }}
    roll = rollFromAcc(acc);
    pitch = pitchFromAcc(acc);
    y[0] = roll;
    y[1] = gyro[0];
    y[2] = pitch;
    y[3] = gyro[1];
    hsmc_init(&state, y); /* x1d(0) = x1(0), x1d'(0) = x2(0) */
    last_us = micros();
    next_us = last_us + PERIOD_US;
}}

void loop()
{{
    float acc[3], gyro[3];
    hsmc_real y[4], u;
    unsigned long now;
{_loop_head("the motors are off")}
    if (!mpuRead(acc, gyro)) {{
        stop({bad});
        return;
    }}
    estimate(acc, gyro, dt, y);
    const int code = hsmc_step(&state, y, dt, &u);
    if (code != HSMC_OK) {{
        stop(code);
        return;
    }}
    writeMotors(u, code);
    HSMC_MARK(2);
    /* an overrun: this period's work did not finish within the period */
    if ((long)(micros() - due) > 0) overruns++;
}}
"""
