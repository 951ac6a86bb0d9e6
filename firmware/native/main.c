/*
 * The firmware core on a pseudo-terminal: what the board does, on the host computer.
 *
 *     softarm_fw_native [--p-max MBAR] [--watchdog MS] [--outputs PATH]
 *
 * Prints {"pressure_port": "/dev/pts/N"} on its first stdout line, then
 * serves the pressure protocol there until SIGINT/SIGTERM (it vents first).
 * With --outputs, every change of the regulator outputs is appended to PATH
 * as "t_ms p1 p2 p3 vents" (what a board would drive its regulators with).
 */
#define _XOPEN_SOURCE 600
#define _DEFAULT_SOURCE
#include "sa_native.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

static volatile sig_atomic_t stop_requested = 0;

static void on_signal(int signum)
{
    (void)signum;
    stop_requested = 1;
}

static uint32_t monotonic_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((uint64_t)ts.tv_sec * 1000u + (uint64_t)ts.tv_nsec / 1000000u);
}

static int write_all(int fd, const uint8_t *data, size_t length)
{
    while (length) {
        ssize_t n = write(fd, data, length);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            return -1;
        }
        data += n;
        length -= (size_t)n;
    }
    return 0;
}

int main(int argc, char **argv)
{
    long p_max = 2500, watchdog = 100;
    const char *outputs_path = NULL;
    FILE *outputs = NULL;
    sa_native board;
    uint16_t last[SA_CHANNELS] = {0, 0, 0};
    uint32_t last_vents = 0;
    int master, slave, i;
    struct termios raw;
    struct sigaction action;

    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--p-max") && i + 1 < argc)
            p_max = strtol(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--watchdog") && i + 1 < argc)
            watchdog = strtol(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--outputs") && i + 1 < argc)
            outputs_path = argv[++i];
        else {
            fprintf(stderr, "usage: %s [--p-max MBAR] [--watchdog MS] [--outputs PATH]\n", argv[0]);
            return 2;
        }
    }
    if (p_max < 1 || p_max > 65535 || watchdog < 1 || watchdog > 65535) {
        fprintf(stderr, "softarm_fw_native: --p-max and --watchdog must be in 1..65535\n");
        return 2;
    }
    if (outputs_path && !(outputs = fopen(outputs_path, "a"))) {
        perror(outputs_path);
        return 2;
    }
    master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) || unlockpt(master)) {
        perror("posix_openpt");
        return 1;
    }
    /* Keep a slave fd open: the host may close and reopen the port. */
    slave = open(ptsname(master), O_RDWR | O_NOCTTY);
    if (slave < 0 || tcgetattr(slave, &raw)) {
        perror("pty slave");
        return 1;
    }
    cfmakeraw(&raw);
    tcsetattr(slave, TCSANOW, &raw);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);

    memset(&action, 0, sizeof action);
    action.sa_handler = on_signal;
    sigaction(SIGINT, &action, NULL);
    sigaction(SIGTERM, &action, NULL);

    sa_native_init(&board, (uint16_t)p_max, (uint16_t)watchdog, SA_DEFAULT_CORRUPT_LIMIT, 0);
    printf("{\"pressure_port\": \"%s\"}\n", ptsname(master));
    fflush(stdout);

    while (!stop_requested) {
        struct pollfd pfd = {master, POLLIN, 0};
        uint8_t buffer[256];
        ssize_t n;
        poll(&pfd, 1, 1);
        board.now_ms = monotonic_ms();
        sa_poll(&board.device); /* the watchdog first, as in the reference device */
        n = read(master, buffer, sizeof buffer);
        if (n > 0)
            sa_receive(&board.device, buffer, (size_t)n);
        if (board.out_length) {
            if (write_all(master, board.out, board.out_length) < 0 && errno != EAGAIN)
                break;
            board.out_length = 0;
        }
        if (outputs && (memcmp(last, board.outputs, sizeof last) || last_vents != board.vents)) {
            memcpy(last, board.outputs, sizeof last);
            last_vents = board.vents;
            fprintf(outputs, "%lu %u %u %u %lu\n", (unsigned long)board.now_ms, last[0], last[1], last[2],
                    (unsigned long)last_vents);
            fflush(outputs);
        }
    }
    /* Leaving: vent, as the board does when it loses power. */
    board.device.hal.vent(board.device.hal.ctx);
    if (outputs) {
        fprintf(outputs, "%lu 0 0 0 %lu\n", (unsigned long)monotonic_ms(), (unsigned long)board.vents);
        fclose(outputs);
    }
    close(slave);
    close(master);
    return 0;
}
