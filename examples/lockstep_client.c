/*
 * A lock-step client of the virtual air-brake ECU in C, on a raw SocketCAN socket (libc only).
 *
 *     cc -O2 -Wall -Wextra -o lockstep_client examples/lockstep_client.c
 *     emulator run --clock lockstep --duration 3 &      (on vcan0; the client is 0x0B, the EBS)
 *     ./lockstep_client vcan0
 *
 * The protocol (docs/bus.md, "Lock-step"; the DBC's SIM_STEP and SIM_STEP_DONE):
 *   - before frame 0, send SIM_STEP_DONE with Frame = 0xFFFFFFFF ("ready"), every 100 ms until
 *     the first SIM_STEP comes;
 *   - on each SIM_STEP k (sent after the ECU's frames of the state at t = k x 10 ms): send the
 *     commands for frame k, then SIM_STEP_DONE with Frame = k. The ECU applies them over
 *     k -> k+1 and sends frame k+1 once every client has answered;
 *   - the SIM_STEP with Last = 1 is the run's last frame: answer it, then end.
 * Every frame carries a 4-bit alive counter (byte 6, bits 0-3) and a CRC-8/SAE-J1850 of bytes 0-6
 * in byte 7, as the ECU checks them; SIM_STEP_DONE's counts the answers from 0 at frame 0's (the
 * READYs count on their own, so that the answers do not depend on how long the start took).
 *
 * Here the commands are a fixed valve pattern (VALVE_COMMANDS, per wheel bit 0 B, bit 1 I,
 * bit 2 E): the front axle applied electronically (B+I) over frames APPLY_FROM..DUMP_FROM-1,
 * dumped (B+E) over DUMP_FROM..PASS_FROM-1, then passed (0); the rear axle passes throughout.
 * An EBS's harness replaces pattern() with its own software's step: read the frame's
 * WHEEL_SPEEDS (and the rest) as they arrive, run one 10 ms step, send its commands.
 *
 * Exit status: 0 after the last frame, 1 on a bad argument or a socket error, 2 when no SIM_STEP
 * came for TIMEOUT_S seconds after the first (the ECU is gone).
 */
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

/* J1939 parameter group numbers of the DBC (proprietary B, data page 0), and the priority. */
enum { PGN_SIM_STEP = 0xFF2D, PGN_SIM_STEP_DONE = 0xFF13, PGN_VALVE_COMMANDS = 0xFF11, PRIORITY = 3 };
/* The bits of an identifier that name the parameter group (data page, PF, PS). */
#define PGN_MASK 0x03FFFF00u
#define READY 0xFFFFFFFFu
#define READY_REPEAT_MS 100
#define TIMEOUT_S 10
/* The valve pattern, in frames of 10 ms. */
enum { APPLY_FROM = 50, DUMP_FROM = 150, PASS_FROM = 200 };
enum { PASS = 0, APPLY = 3, DUMP = 5 };

/* CRC-8/SAE-J1850: polynomial 0x1D, initial value 0xFF, final xor 0xFF, not reflected. */
static uint8_t crc8(const uint8_t *data, size_t n) {
    uint8_t crc = 0xFF;
    for (size_t i = 0; i < n; i++) {
        crc ^= data[i];
        for (int b = 0; b < 8; b++)
            crc = (crc & 0x80) ? (uint8_t)((crc << 1) ^ 0x1D) : (uint8_t)(crc << 1);
    }
    return crc ^ 0xFF;
}

static canid_t j1939_id(unsigned pgn, unsigned sa) {
    return CAN_EFF_FLAG | ((canid_t)PRIORITY << 26) | ((canid_t)pgn << 8) | (sa & 0xFF);
}

/* Counter into byte 6 (bits 0-3), CRC into byte 7; then send. */
static int send_sealed(int s, struct can_frame *f, uint8_t *counter) {
    f->data[6] = (uint8_t)((f->data[6] & 0xF0) | (*counter & 0x0F));
    *counter = (uint8_t)((*counter + 1) & 0x0F);
    f->data[7] = crc8(f->data, 7);
    if (write(s, f, sizeof *f) != (ssize_t)sizeof *f) {
        perror("write");
        return -1;
    }
    return 0;
}

static int send_done(int s, unsigned sa, uint32_t frame, uint8_t *counter) {
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = j1939_id(PGN_SIM_STEP_DONE, sa);
    f.can_dlc = 8;
    for (int i = 0; i < 4; i++)
        f.data[i] = (uint8_t)(frame >> (8 * i)); /* Frame: bits 0-31, little-endian */
    return send_sealed(s, &f, counter);
}

/* The valve pattern of frame k: one 3-bit command per wheel, FL FR RL RR. */
static void pattern(uint32_t k, unsigned cmd[4]) {
    unsigned front = k >= APPLY_FROM && k < DUMP_FROM ? APPLY : k >= DUMP_FROM && k < PASS_FROM ? DUMP : PASS;
    cmd[0] = cmd[1] = front;
    cmd[2] = cmd[3] = PASS;
}

static int send_valves(int s, unsigned sa, uint32_t k, uint8_t *counter) {
    unsigned cmd[4];
    pattern(k, cmd);
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = j1939_id(PGN_VALVE_COMMANDS, sa);
    f.can_dlc = 8;
    uint16_t bits = (uint16_t)(cmd[0] | cmd[1] << 3 | cmd[2] << 6 | cmd[3] << 9); /* ValvesFL at bit 0 ... */
    f.data[0] = (uint8_t)bits;
    f.data[1] = (uint8_t)(bits >> 8);
    return send_sealed(s, &f, counter);
}

static long now_ms(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1000L + t.tv_nsec / 1000000L;
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: %s IFNAME [SOURCE_ADDRESS]   (e.g. vcan0 0x0B)\n", argv[0]);
        return 1;
    }
    unsigned sa = 0x0B;
    if (argc == 3) {
        char *end;
        unsigned long v = strtoul(argv[2], &end, 0);
        if (*end != '\0' || v > 0xFD) {
            fprintf(stderr, "%s: source address %s: expected 0 to 0xFD\n", argv[0], argv[2]);
            return 1;
        }
        sa = (unsigned)v;
    }
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("socket(PF_CAN)");
        return 1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    strncpy(ifr.ifr_name, argv[1], IFNAMSIZ - 1);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        fprintf(stderr, "%s: no CAN interface %s: %s\n", argv[0], argv[1], strerror(errno));
        return 1;
    }
    /* Only SIM_STEP reaches this socket; a harness that reads WHEEL_SPEEDS adds its filter here. */
    struct can_filter filter = {.can_id = CAN_EFF_FLAG | (PGN_SIM_STEP << 8), .can_mask = CAN_EFF_FLAG | PGN_MASK};
    setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, &filter, sizeof filter);
    struct sockaddr_can addr = {.can_family = AF_CAN, .can_ifindex = ifr.ifr_ifindex};
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        perror("bind");
        return 1;
    }
    /* The answers' counter starts at 0 with frame 0's; the READYs count on their own. */
    uint8_t ready_counter = 0, done_counter = 0, valves_counter = 0;
    int started = 0;
    long last_step = now_ms(), next_ready = 0;
    unsigned long answered = 0, bad = 0;
    for (;;) {
        if (!started && now_ms() >= next_ready) {
            if (send_done(s, sa, READY, &ready_counter) < 0)
                return 1;
            next_ready = now_ms() + READY_REPEAT_MS;
        }
        struct pollfd p = {.fd = s, .events = POLLIN};
        int ready = poll(&p, 1, started ? 1000 : READY_REPEAT_MS);
        if (ready < 0 && errno != EINTR) {
            perror("poll");
            return 1;
        }
        if (ready <= 0) {
            if (started && now_ms() - last_step > TIMEOUT_S * 1000L) {
                fprintf(stderr, "no SIM_STEP for %d s after frame %lu: the ECU is gone\n", TIMEOUT_S, answered - 1);
                return 2;
            }
            continue;
        }
        struct can_frame f;
        if (read(s, &f, sizeof f) != (ssize_t)sizeof f)
            continue;
        if (f.can_dlc != 8 || f.data[7] != crc8(f.data, 7)) {
            bad++;
            continue;
        }
        uint32_t k = (uint32_t)f.data[0] | (uint32_t)f.data[1] << 8 | (uint32_t)f.data[2] << 16 |
                     (uint32_t)f.data[3] << 24;
        int last = f.data[4] & 1;
        started = 1;
        last_step = now_ms();
        if (send_valves(s, sa, k, &valves_counter) < 0 || send_done(s, sa, k, &done_counter) < 0)
            return 1;
        answered++;
        if (last)
            break;
    }
    printf("lock-step client 0x%02X: %lu frames answered, %lu SIM_STEP frames with a bad CRC\n", sa, answered, bad);
    close(s);
    return 0;
}
