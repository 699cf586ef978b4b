/* dummyarm-sim: runs the real firmware ELF as an ATmega2560 at 16 MHz on libsimavr.
 *
 * Drives the six joint voltages from a schedule (file, pipe in lock-step, or constants),
 * exposes UART0 as a pty or as stdin/stdout, runs as fast as possible or paced to the wall
 * clock, and can time every interrupt for the benchmarks. `dummyarm-sim --help` and
 * docs/firmware.md describe the options. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <avr_adc.h>
#include <avr_eeprom.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>

#include "board_config.h"

#define F_CPU_HZ 16000000ull
#define CYCLES_PER_US (F_CPU_HZ / 1000000ull)
#define CHUNK_CYCLES (100ull * CYCLES_PER_US) /* I/O and pacing every 100 us simulated */
#define N_JOINTS 6
#define N_CHANNELS 16
#define N_VECTORS 57 /* ATmega2560 interrupt vectors, 4 bytes (a JMP) each */
#define ISR_ENTRY_CYCLES 5u
#define RX_FIFO_LEN 65536u
#define EEPROM_BYTES 4096u

/* ATmega2560 USART0 registers, data-space addresses. */
#define REG_UCSR0A 0xC0
#define REG_UCSR0B 0xC1
#define REG_UBRR0L 0xC4
#define REG_UBRR0H 0xC5
#define REG_TIMSK1 0x6F

static const int joint_channels[N_JOINTS] = BOARD_JOINT_CHANNELS;

typedef struct step {
    avr_cycle_count_t at; /* cycles from reset */
    int mv[N_JOINTS];
} step_t;

typedef struct options {
    const char *firmware;
    const char *uart; /* stdio, pty, none */
    const char *pty_file;
    const char *schedule;
    int schedule_fd;
    int ack_fd;
    int mv[N_JOINTS];
    int realtime;
    double duration_s;
    const char *tx_times;
    int eol_byte;
    const char *isr_stats;
    const char *eeprom;
    double stop_timer_s;
    int pty_wait;
} options_t;

static struct {
    avr_t *avr;
    options_t opt;
    /* schedule */
    step_t *steps;
    size_t n_steps, cap_steps, cursor;
    int sched_fd; /* -1 once everything is read */
    char line[512];
    size_t line_len;
    /* uart */
    int in_fd, out_fd;
    uint8_t rx[RX_FIFO_LEN];
    size_t rx_head, rx_tail;
    /* --ack-fd: host bytes up to rx_ready may enter the UART; those up to rx_marked from cycle
     * rx_mark_at on (the schedule line after they were read), the rest once the next line comes */
    size_t rx_ready, rx_marked;
    avr_cycle_count_t rx_mark_at;
    int xoff;
    uint8_t tx[8192];
    size_t tx_len;
    unsigned long long tx_bytes, rx_bytes, tx_lost, tx_written;
    FILE *tx_times;
    /* interrupts */
    struct {
        int vector;
        uint16_t sp;
        avr_cycle_count_t start;
    } isr_stack[8];
    int isr_depth;
    unsigned long long isr_count[N_VECTORS], isr_cycles[N_VECTORS];
    volatile sig_atomic_t stop;
} sim;

static void die(const char *msg) {
    fprintf(stderr, "dummyarm-sim: %s\n", msg);
    exit(2);
}

static void usage(FILE *f) {
    fprintf(
        f,
        "usage: dummyarm-sim [options] [FIRMWARE.elf]\n"
        "Run the dummyarm firmware (default build/firmware/dummyarm.elf) as an ATmega2560\n"
        "at 16 MHz.\n\n"
        "  --uart stdio|pty|none  UART0 as a byte stream on stdout with commands from stdin\n"
        "                         (default), as a pty (path printed on stderr), or off\n"
        "  --pty-file FILE        also write the pty's path to FILE once it is open\n"
        "  --pty-wait             when the pty's reader falls behind, pause the simulation\n"
        "                         instead of losing bytes (for tests on a loaded machine)\n"
        "  --mv MV0,..,MV5        constant joint voltages in mV, joint order (default 2500)\n"
        "  --schedule FILE        voltage schedule, lines 't_s mv0 .. mv5', piecewise constant\n"
        "                         from t_s on; a FIFO is read in lock-step like --schedule-fd\n"
        "  --schedule-fd N        read the schedule from open descriptor N (a pipe): as fast\n"
        "                         as possible never runs past the last time received\n"
        "  --ack-fd N             lock-step: hold UART bytes until the next schedule line\n"
        "                         comes, then write them and a line 't_us bytes' to N: the\n"
        "                         time reached before that line, the bytes on the pty in all\n"
        "  --realtime             pace simulated time to the wall clock\n"
        "  --duration S           stop after S simulated seconds (default: run until a signal)\n"
        "  --tx-times FILE        simulated time (us) at which each message ends on the line\n"
        "  --eol-byte N           the byte that ends a message for --tx-times (default 0, the\n"
        "                         frame delimiter; 10 for a text firmware's lines)\n"
        "  --isr-stats FILE       at exit, JSON with entries and cycles per interrupt vector\n"
        "                         ('-' for stderr)\n"
        "  --eeprom FILE          load the EEPROM from FILE (erased if absent) and save it\n"
        "                         back at exit, so device id and calibration persist\n"
        "  --stop-timer-at S      fault injection: clear TIMSK1 at S simulated seconds, as if\n"
        "                         the sampling timer died (the watchdog must reset the board)\n"
        "joint N drives analog channel %d,%d,%d,%d,%d,%d (firmware/src/board_config.h).\n",
        joint_channels[0], joint_channels[1], joint_channels[2], joint_channels[3],
        joint_channels[4], joint_channels[5]);
}

static int parse_mv_list(const char *s, int *mv) {
    for (int j = 0; j < N_JOINTS; j++) {
        char *end;
        long v = strtol(s, &end, 10);
        if (end == s || v < 0 || v > 5000 || (j < N_JOINTS - 1 && *end != ',')) {
            return 0;
        }
        mv[j] = (int)v;
        s = end + 1;
    }
    return 1;
}

static void parse_args(int argc, char **argv, options_t *o) {
    memset(o, 0, sizeof *o);
    o->firmware = "build/firmware/dummyarm.elf";
    o->uart = "stdio";
    o->schedule_fd = -1;
    o->ack_fd = -1;
    for (int j = 0; j < N_JOINTS; j++) {
        o->mv[j] = 2500;
    }
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        int takes = 1;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            exit(0);
        } else if (!strcmp(a, "--realtime")) {
            o->realtime = 1;
            takes = 0;
        } else if (!strcmp(a, "--pty-wait")) {
            o->pty_wait = 1;
            takes = 0;
        } else if (a[0] != '-') {
            o->firmware = a;
            takes = 0;
        } else if (!v) {
            fprintf(stderr, "dummyarm-sim: %s needs a value\n", a);
            exit(2);
        } else if (!strcmp(a, "--uart")) {
            o->uart = v;
            if (strcmp(v, "stdio") && strcmp(v, "pty") && strcmp(v, "none")) {
                die("--uart takes stdio, pty or none");
            }
        } else if (!strcmp(a, "--pty-file")) {
            o->pty_file = v;
        } else if (!strcmp(a, "--mv")) {
            if (!parse_mv_list(v, o->mv)) {
                die("--mv takes six comma-separated millivolt values, 0..5000");
            }
        } else if (!strcmp(a, "--schedule")) {
            o->schedule = v;
        } else if (!strcmp(a, "--schedule-fd")) {
            o->schedule_fd = atoi(v);
        } else if (!strcmp(a, "--ack-fd")) {
            o->ack_fd = atoi(v);
        } else if (!strcmp(a, "--duration")) {
            o->duration_s = atof(v);
            if (o->duration_s <= 0) {
                die("--duration takes a positive number of seconds");
            }
        } else if (!strcmp(a, "--tx-times")) {
            o->tx_times = v;
        } else if (!strcmp(a, "--eol-byte")) {
            o->eol_byte = atoi(v);
            if (o->eol_byte < 0 || o->eol_byte > 255) {
                die("--eol-byte takes 0..255");
            }
        } else if (!strcmp(a, "--stop-timer-at")) {
            o->stop_timer_s = atof(v);
        } else if (!strcmp(a, "--eeprom")) {
            o->eeprom = v;
        } else if (!strcmp(a, "--isr-stats")) {
            o->isr_stats = v;
        } else {
            fprintf(stderr, "dummyarm-sim: unknown option %s (see --help)\n", a);
            exit(2);
        }
        i += takes;
    }
}

/* ---------------- voltage schedule ---------------- */

static void add_step(avr_cycle_count_t at, const int *mv) {
    if (sim.n_steps && at < sim.steps[sim.n_steps - 1].at) {
        die("schedule times must not go backwards");
    }
    if (sim.cursor > 4096 && sim.cursor * 2 > sim.n_steps) {
        /* Lookups only move forward: forget what lies behind the cursor. */
        memmove(sim.steps, sim.steps + sim.cursor, (sim.n_steps - sim.cursor) * sizeof(step_t));
        sim.n_steps -= sim.cursor;
        sim.cursor = 0;
    }
    if (sim.n_steps == sim.cap_steps) {
        sim.cap_steps = sim.cap_steps ? 2 * sim.cap_steps : 1024;
        sim.steps = realloc(sim.steps, sim.cap_steps * sizeof(step_t));
        if (!sim.steps) {
            die("out of memory for the schedule");
        }
    }
    sim.steps[sim.n_steps].at = at;
    memcpy(sim.steps[sim.n_steps].mv, mv, sizeof(int) * N_JOINTS);
    sim.n_steps++;
}

static void parse_line(char *line) {
    char *p = line;
    while (*p == ' ' || *p == '\t') {
        p++;
    }
    if (*p == 0 || *p == '#' || *p == '\n' || *p == '\r') {
        return;
    }
    double t;
    int mv[N_JOINTS];
    if (sscanf(p, "%lf %d %d %d %d %d %d", &t, &mv[0], &mv[1], &mv[2], &mv[3], &mv[4], &mv[5]) !=
            7 ||
        t < 0) {
        fprintf(stderr, "dummyarm-sim: bad schedule line: %s\n", line);
        exit(2);
    }
    for (int j = 0; j < N_JOINTS; j++) {
        mv[j] = mv[j] < 0 ? 0 : mv[j] > 5000 ? 5000 : mv[j];
    }
    add_step((avr_cycle_count_t)(t * (double)F_CPU_HZ + 0.5), mv);
}

/* Reads what the schedule descriptor has; blocks for at least one byte when `wait`. Returns 0
 * at end of file. */
static int read_schedule(int wait) {
    char buf[4096];
    if (!wait) {
        struct pollfd p = {sim.sched_fd, POLLIN, 0};
        if (poll(&p, 1, 0) <= 0) {
            return 1;
        }
    }
    ssize_t n = read(sim.sched_fd, buf, sizeof buf);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) {
        return 1;
    }
    if (n <= 0) {
        if (sim.line_len) {
            sim.line[sim.line_len] = 0;
            parse_line(sim.line);
            sim.line_len = 0;
        }
        close(sim.sched_fd);
        sim.sched_fd = -1;
        return 0;
    }
    for (ssize_t i = 0; i < n; i++) {
        if (buf[i] == '\n') {
            sim.line[sim.line_len] = 0;
            parse_line(sim.line);
            sim.line_len = 0;
        } else if (sim.line_len + 1 < sizeof sim.line) {
            sim.line[sim.line_len++] = buf[i];
        }
    }
    return 1;
}

static void open_schedule(void) {
    sim.sched_fd = -1;
    add_step(0, sim.opt.mv); /* the --mv values hold until the schedule's first time */
    if (sim.opt.schedule_fd >= 0) {
        sim.sched_fd = sim.opt.schedule_fd;
    } else if (sim.opt.schedule) {
        sim.sched_fd = open(sim.opt.schedule, O_RDONLY);
        if (sim.sched_fd < 0) {
            fprintf(stderr, "dummyarm-sim: cannot open schedule %s: %s\n", sim.opt.schedule,
                    strerror(errno));
            exit(2);
        }
        struct stat st;
        if (fstat(sim.sched_fd, &st) == 0 && S_ISREG(st.st_mode)) {
            while (read_schedule(1)) {
            }
        }
    }
}

static const int *voltages_now(void) {
    avr_cycle_count_t now = sim.avr->cycle;
    while (sim.cursor + 1 < sim.n_steps && sim.steps[sim.cursor + 1].at <= now) {
        sim.cursor++;
    }
    return sim.steps[sim.cursor].mv;
}

static void on_adc_trigger(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    const int *mv = voltages_now();
    uint32_t channel_mv[N_CHANNELS] = {0};
    for (int j = 0; j < N_JOINTS; j++) {
        channel_mv[joint_channels[j]] = (uint32_t)mv[j];
    }
    for (int c = 0; c < 8; c++) {
        avr_raise_irq(avr_io_getirq(sim.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + c),
                      channel_mv[c]);
    }
}

/* ---------------- UART ---------------- */

static void flush_tx(void) {
    size_t off = 0;
    while (off < sim.tx_len) {
        ssize_t n = write(sim.out_fd, sim.tx + off, sim.tx_len - off);
        if (n > 0) {
            off += (size_t)n;
            sim.tx_written += (unsigned long long)n;
        } else if (n < 0 && errno == EINTR) {
            continue;
        } else if (n < 0 && errno == EAGAIN && sim.opt.pty_wait && !sim.stop) {
            /* --pty-wait: a slow reader pauses the simulation instead of losing bytes. */
            struct pollfd p = {sim.out_fd, POLLOUT, 0};
            poll(&p, 1, 100);
        } else if (n < 0 && (errno == EAGAIN || errno == EIO)) {
            /* Nobody reads the pty: the bytes are lost, as with a real USB bridge. */
            sim.tx_lost += sim.tx_len - off;
            break;
        } else {
            sim.stop = 1; /* stdout closed */
            break;
        }
    }
    sim.tx_len = 0;
}

static void on_uart_output(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    uint8_t byte = (uint8_t)value;
    sim.tx_bytes++;
    if (sim.tx_times && byte == sim.opt.eol_byte) {
        fprintf(sim.tx_times, "%llu\n", (unsigned long long)(sim.avr->cycle / CYCLES_PER_US));
    }
    if (sim.out_fd < 0) {
        return;
    }
    if (sim.tx_len == sizeof sim.tx) {
        flush_tx();
    }
    sim.tx[sim.tx_len++] = byte;
}

static void on_uart_xon(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    sim.xoff = 0;
}

static void on_uart_xoff(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    sim.xoff = 1;
}

static int holding_tx(void);

/* The end of the host bytes the UART may take now. In lock-step with --ack-fd the host's clock
 * runs up to a schedule period ahead of the simulation, so a byte it sent enters the UART only
 * from the first schedule time after it was read: never before it was sent. */
static size_t rx_end(void) {
    if (!holding_tx()) {
        return sim.rx_head;
    }
    if (sim.rx_mark_at <= sim.avr->cycle) {
        sim.rx_ready = sim.rx_marked;
    }
    return sim.rx_ready;
}

/* A schedule line for `at` arrived: the bytes read before it may enter from `at` on. */
static void mark_rx(avr_cycle_count_t at) {
    rx_end();
    sim.rx_marked = sim.rx_head;
    sim.rx_mark_at = at;
}

/* One received byte per character time at the baud the firmware set, like a real line. */
static avr_cycle_count_t feed_rx(struct avr_t *avr, avr_cycle_count_t when, void *param) {
    (void)param;
    uint8_t *d = avr->data;
    uint32_t ubrr = (uint32_t)d[REG_UBRR0L] | ((uint32_t)(d[REG_UBRR0H] & 0x0F) << 8);
    uint32_t cycles_per_bit = (ubrr + 1u) * ((d[REG_UCSR0A] & 0x02) ? 8u : 16u);
    int rx_enabled = (d[REG_UCSR0B] & 0x10) != 0;
    if (rx_enabled && !sim.xoff && sim.rx_tail != rx_end()) {
        uint8_t byte = sim.rx[sim.rx_tail];
        sim.rx_tail = (sim.rx_tail + 1) % RX_FIFO_LEN;
        sim.rx_bytes++;
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), byte);
    }
    return when + 10u * cycles_per_bit;
}

static void read_input(void) {
    if (sim.in_fd < 0) {
        return;
    }
    for (;;) {
        size_t space = (sim.rx_tail + RX_FIFO_LEN - sim.rx_head - 1) % RX_FIFO_LEN;
        if (space == 0) {
            return; /* the host is far ahead of the line; read more later */
        }
        size_t chunk = RX_FIFO_LEN - sim.rx_head;
        if (chunk > space) {
            chunk = space;
        }
        ssize_t n = read(sim.in_fd, sim.rx + sim.rx_head, chunk);
        if (n > 0) {
            sim.rx_head = (sim.rx_head + (size_t)n) % RX_FIFO_LEN;
            continue;
        }
        if (n == 0 && sim.in_fd == STDIN_FILENO) {
            sim.in_fd = -1; /* stdin closed: keep running, nothing more to receive */
        }
        return; /* EAGAIN, or EIO while no one holds the pty open */
    }
}

static void open_pty(void) {
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) || unlockpt(master)) {
        die("cannot open a pty");
    }
    const char *path = ptsname(master);
    /* Hold the slave open in raw mode, so the master never sees a hang-up between clients. */
    int slave = open(path, O_RDWR | O_NOCTTY);
    struct termios tio;
    if (slave < 0 || tcgetattr(slave, &tio)) {
        die("cannot configure the pty");
    }
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(master, F_SETFL, O_NONBLOCK);
    sim.in_fd = master;
    sim.out_fd = master;
    fprintf(stderr, "dummyarm-sim: uart0 on %s\n", path);
    if (sim.opt.pty_file) {
        char tmp[4096];
        snprintf(tmp, sizeof tmp, "%s.tmp", sim.opt.pty_file);
        FILE *f = fopen(tmp, "w");
        if (!f || fprintf(f, "%s\n", path) < 0 || fclose(f) || rename(tmp, sim.opt.pty_file)) {
            die("cannot write the --pty-file");
        }
    }
}

/* ---------------- interrupt timing ---------------- */

static uint16_t stack_pointer(void) {
    return (uint16_t)(sim.avr->data[R_SPL] | (sim.avr->data[R_SPH] << 8));
}

/* Called after every instruction: an interrupt shows as the PC on its vector; it ends when
 * RETI pops the 3-byte return address, i.e. the stack pointer rises above its entry value. */
static void track_isr(void) {
    avr_t *avr = sim.avr;
    uint16_t sp = stack_pointer();
    while (sim.isr_depth > 0 && sp >= sim.isr_stack[sim.isr_depth - 1].sp + 3u) {
        sim.isr_depth--;
        int v = sim.isr_stack[sim.isr_depth].vector;
        sim.isr_cycles[v] += avr->cycle - sim.isr_stack[sim.isr_depth].start + ISR_ENTRY_CYCLES;
        sim.isr_count[v]++;
    }
    uint32_t pc = avr->pc;
    if (pc > 0 && pc < 4u * N_VECTORS && pc % 4u == 0 && sim.isr_depth < 8) {
        sim.isr_stack[sim.isr_depth].vector = (int)(pc / 4u);
        sim.isr_stack[sim.isr_depth].sp = sp;
        sim.isr_stack[sim.isr_depth].start = avr->cycle;
        sim.isr_depth++;
    }
}

static void write_isr_stats(double wall_s) {
    FILE *f = strcmp(sim.opt.isr_stats, "-") ? fopen(sim.opt.isr_stats, "w") : stderr;
    if (!f) {
        die("cannot write --isr-stats");
    }
    fprintf(f, "{\"cycles\": %llu, \"f_cpu_hz\": %llu, \"wall_s\": %.3f, \"tx_bytes\": %llu, ",
            (unsigned long long)sim.avr->cycle, F_CPU_HZ, wall_s, sim.tx_bytes);
    fprintf(f, "\"vectors\": {");
    int first = 1;
    for (int v = 0; v < N_VECTORS; v++) {
        if (sim.isr_count[v]) {
            fprintf(f, "%s\"%d\": {\"count\": %llu, \"cycles\": %llu}", first ? "" : ", ", v,
                    sim.isr_count[v], sim.isr_cycles[v]);
            first = 0;
        }
    }
    fprintf(f, "}}\n");
    if (f != stderr) {
        fclose(f);
    }
}

/* ---------------- EEPROM file ---------------- */

/* simavr's EEPROM itself. Its ioctl answers -1 even on success, and some versions refuse a
 * range that reaches the last byte, so take the pointer it offers (ee = NULL) instead. */
static uint8_t *eeprom_memory(void) {
    avr_eeprom_desc_t desc = {NULL, 0, 0};
    avr_ioctl(sim.avr, AVR_IOCTL_EEPROM_GET, &desc);
    if (!desc.ee) {
        die("simavr gives no access to the EEPROM");
    }
    return desc.ee;
}

static void load_eeprom(void) {
    FILE *f = fopen(sim.opt.eeprom, "rb");
    if (!f) {
        return; /* a new board: simavr starts with an erased EEPROM */
    }
    size_t n = fread(eeprom_memory(), 1, EEPROM_BYTES, f);
    fclose(f);
    if (n != EEPROM_BYTES) {
        die("the --eeprom image is not 4096 bytes");
    }
}

static void save_eeprom(void) {
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", sim.opt.eeprom);
    FILE *f = fopen(tmp, "wb");
    if (!f || fwrite(eeprom_memory(), 1, EEPROM_BYTES, f) != EEPROM_BYTES || fclose(f) ||
        rename(tmp, sim.opt.eeprom)) {
        die("cannot save the --eeprom image");
    }
}

/* ---------------- main loop ---------------- */

static double wall_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* --ack-fd: UART bytes are held back and written out only when the next schedule line comes,
 * with a line 't_us bytes' saying the simulation had reached t_us and put `bytes` on the pty in
 * all. A host reading them before it moves its own clock on receives what was sent up to one
 * schedule time at exactly the next one, while the simulation of the next step already runs. */
static int holding_tx(void) {
    return sim.opt.ack_fd >= 0 && sim.sched_fd >= 0;
}

static void ack_reached(avr_cycle_count_t reached) {
    flush_tx();
    if (sim.opt.ack_fd < 0) {
        return;
    }
    char msg[64];
    int len = snprintf(msg, sizeof msg, "%llu %llu\n",
                       (unsigned long long)(reached / CYCLES_PER_US), sim.tx_written);
    if (write(sim.opt.ack_fd, msg, (size_t)len) != len) {
        sim.opt.ack_fd = -1; /* the host stopped listening: it is closing the run */
    }
}

/* Where the next chunk may end: `want`, or in lock-step the schedule's last time if that comes
 * first. Ending chunks exactly there (not at the last 100 us boundary before it) keeps every
 * sampling instant on the same side of each schedule time however the chunks fall. */
static avr_cycle_count_t schedule_cover(avr_cycle_count_t want) {
    while (sim.sched_fd >= 0 && sim.steps[sim.n_steps - 1].at <= sim.avr->cycle) {
        if (sim.opt.realtime) {
            read_schedule(0); /* paced to the clock: hold the last voltages, never wait */
            return want;
        }
        avr_cycle_count_t reached = sim.steps[sim.n_steps - 1].at;
        /* Wait for the writer, but keep taking host bytes meanwhile. */
        struct pollfd p[2] = {{sim.sched_fd, POLLIN, 0}, {sim.in_fd, POLLIN, 0}};
        int np = sim.in_fd >= 0 ? 2 : 1;
        if (poll(p, (nfds_t)np, 200) < 0 && errno != EINTR) {
            die("poll failed");
        }
        if (sim.stop) {
            return sim.avr->cycle;
        }
        if (np == 2 && p[1].revents) {
            read_input();
        }
        if (p[0].revents) {
            read_schedule(1);
            if (sim.sched_fd < 0 || sim.steps[sim.n_steps - 1].at > reached) {
                ack_reached(reached);
                mark_rx(sim.steps[sim.n_steps - 1].at);
            }
        }
    }
    if (sim.sched_fd >= 0 && !sim.opt.realtime && sim.steps[sim.n_steps - 1].at < want) {
        return sim.steps[sim.n_steps - 1].at;
    }
    return want;
}

/* One-shot fault: the sampling timer's interrupt is disabled behind the firmware's back. */
static avr_cycle_count_t stop_timer(struct avr_t *avr, avr_cycle_count_t when, void *param) {
    (void)when;
    (void)param;
    avr->data[REG_TIMSK1] = 0;
    fprintf(stderr, "dummyarm-sim: fault: TIMSK1 cleared at %.6f s\n",
            (double)avr->cycle / F_CPU_HZ);
    return 0;
}

static void on_signal(int sig) {
    (void)sig;
    sim.stop = 1;
}

int main(int argc, char **argv) {
    parse_args(argc, argv, &sim.opt);
    /* simavr may print on stdout; keep stdout for the UART bytes alone. */
    int stdout_fd = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    signal(SIGPIPE, SIG_IGN);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (access(sim.opt.firmware, R_OK) || elf_read_firmware(sim.opt.firmware, &fw)) {
        fprintf(stderr, "dummyarm-sim: cannot load %s (run `make firmware`)\n", sim.opt.firmware);
        return 2;
    }
    avr_t *avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        die("simavr has no atmega2560 core");
    }
    sim.avr = avr;
    avr_init(avr);
    avr->log = 1;
    avr_load_firmware(avr, &fw);
    avr->frequency = (uint32_t)F_CPU_HZ;
    avr->vcc = avr->avcc = avr->aref = 5000;
    if (sim.opt.eeprom) {
        load_eeprom();
    }

    open_schedule();
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER),
                            on_adc_trigger, NULL);
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~AVR_UART_FLAG_STDIO;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_output, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_uart_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_uart_xoff, NULL);
    avr_cycle_timer_register(avr, 1000, feed_rx, NULL);
    if (sim.opt.stop_timer_s > 0) {
        avr_cycle_timer_register(avr, (avr_cycle_count_t)(sim.opt.stop_timer_s * F_CPU_HZ),
                                 stop_timer, NULL);
    }

    sim.in_fd = -1;
    sim.out_fd = -1;
    if (!strcmp(sim.opt.uart, "pty")) {
        open_pty();
    } else if (!strcmp(sim.opt.uart, "stdio")) {
        sim.in_fd = STDIN_FILENO;
        sim.out_fd = stdout_fd;
        fcntl(STDIN_FILENO, F_SETFL, fcntl(STDIN_FILENO, F_GETFL) | O_NONBLOCK);
    }
    if (sim.opt.tx_times && !(sim.tx_times = fopen(sim.opt.tx_times, "w"))) {
        die("cannot write --tx-times");
    }

    avr_cycle_count_t end =
        sim.opt.duration_s > 0 ? (avr_cycle_count_t)(sim.opt.duration_s * F_CPU_HZ) : 0;
    int track = sim.opt.isr_stats != NULL;
    double wall_start = wall_now();
    int status = 0;
    while (!sim.stop && (end == 0 || avr->cycle < end)) {
        avr_cycle_count_t chunk_end = schedule_cover(avr->cycle + CHUNK_CYCLES);
        while (avr->cycle < chunk_end) {
            int state = avr_run(avr);
            if (state == cpu_Done || state == cpu_Crashed) {
                fprintf(stderr, "dummyarm-sim: the MCU %s at %.6f s (pc 0x%05x)\n",
                        state == cpu_Crashed ? "crashed" : "stopped", (double)avr->cycle / F_CPU_HZ,
                        (unsigned)avr->pc);
                status = 3;
                sim.stop = 1;
                break;
            }
            if (track) {
                track_isr();
            }
        }
        if (!holding_tx()) {
            flush_tx();
        }
        read_input();
        /* A watchdog (or any) reset clears simavr's cycle timers: restart the receive line. */
        if (avr_cycle_timer_status(avr, feed_rx, NULL) == 0) {
            avr_cycle_timer_register(avr, 1000, feed_rx, NULL);
        }
        if (sim.opt.realtime) {
            double ahead = (double)avr->cycle / F_CPU_HZ - (wall_now() - wall_start);
            if (ahead > 0.002) {
                usleep((useconds_t)(ahead * 1e6));
            }
        }
    }
    flush_tx();
    double wall_s = wall_now() - wall_start;
    double sim_s = (double)avr->cycle / F_CPU_HZ;
    if (sim.tx_times) {
        fclose(sim.tx_times);
    }
    if (sim.opt.isr_stats) {
        write_isr_stats(wall_s);
    }
    if (sim.opt.eeprom) {
        save_eeprom();
    }
    fprintf(stderr,
            "dummyarm-sim: %.3f s simulated in %.3f s (%.1fx real time), %llu bytes sent, "
            "%llu received, %llu lost with no reader\n",
            sim_s, wall_s, wall_s > 0 ? sim_s / wall_s : 0.0, sim.tx_bytes, sim.rx_bytes,
            sim.tx_lost);
    return status;
}
