/*
 * avrsim shim: a small C layer over simavr (libsimavr 1.6) for the Rust
 * crate `avrsim`. It owns one simulated AVR, runs the core in chunks
 * (one call per chunk, not per instruction), applies host input edges at
 * their cycle, records level changes of watched output pins (including the
 * timer compare outputs), captures UART0 transmit bytes and measures the
 * latency from an external-interrupt edge to the core entering its vector.
 *
 * Written for this project; it uses only simavr's public headers.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <stdio.h>
#include <stdarg.h>

#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_io.h>
#include <simavr/sim_irq.h>
#include <simavr/sim_regbit.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_timer.h>
#include <simavr/avr_uart.h>
#include <simavr/avr_extint.h>

/* defined in libsimavr; its header (sim_core_decl.h) defines it, so declare */
extern avr_kind_t *avr_kind[];

#define MAX_PORTS 12
#define MAX_WATCH 32
#define MAX_TCOMP 16
#define MAX_EINT 8

/* ---- types shared with Rust (keep in sync with src/sys.rs) ---- */
typedef struct {
	uint64_t cycle;
	uint8_t port; /* 'A'.. */
	uint8_t bit;
	uint8_t high;
	uint8_t _pad[5];
} avrsim_edge_t;

typedef struct {
	uint64_t cycle;
	uint8_t port;
	uint8_t bit;
	uint8_t high;
	uint8_t _pad[5];
} avrsim_change_t;

typedef struct {
	uint8_t vector;        /* vector number (INT0 = 1 on the m328p) */
	uint8_t port, bit;     /* its pin */
	uint8_t _pad;
	uint32_t byte_addr;    /* vector byte address (vector * vector_size) */
	uint64_t count;        /* serviced edges measured */
	uint64_t max;          /* max latency, cycles */
	uint64_t sum;          /* sum of latencies, cycles */
	uint64_t missed;       /* edges superseded before being serviced */
} avrsim_eint_stats_t;

enum { AVRSIM_RUNNING = 0, AVRSIM_DONE = 1, AVRSIM_CRASHED = 2 };

/* The stack paint: not 0 (what .bss and most locals hold) nor 0xff. */
#define AVRSIM_STACK_PAINT 0xa5

/* ---- internal ---- */
typedef struct {
	char name; /* copied: io is freed when simavr terminates the core */
	avr_ioport_t *io;
} port_t;

typedef struct {
	avr_timer_t *t;
	int comp;
	avr_ioport_t *io; /* port of its pin */
	uint8_t bit;
	int level;
} tcomp_t;

typedef struct {
	avr_ioport_t *io;
	char name;
	uint8_t bit;
	int level;
	int tcomp; /* index in tcomps, or -1 */
} watch_t;

typedef struct {
	avr_extint_t *ext;
	int idx;
	avr_ioport_t *io;
	int pending;
	uint64_t pending_cycle;
	avrsim_eint_stats_t st;
} eint_t;

typedef struct avrsim {
	avr_t *avr;
	int terminated;
	uint8_t *data_copy; /* snapshot of data space at termination */
	uint32_t data_len;
	int final_state;

	port_t ports[MAX_PORTS];
	int nports;
	tcomp_t tcomps[MAX_TCOMP];
	int ntcomps;
	watch_t watch[MAX_WATCH];
	int nwatch;
	eint_t eints[MAX_EINT];
	int neints;

	avrsim_change_t *changes;
	size_t nchanges, capchanges;
	uint8_t *uart;
	size_t nuart, capuart;

	uint16_t static_end; /* first data address above .data + .bss */
	uint64_t wake_at; /* cycle of the armed wake timer, 0 = none */
	int patched_mode14; /* timers whose WGM mode 14 entry was corrected */

	/* Optional profile, per flash word: the cycles spent in the instruction
	 * starting there (an interrupt's entry counts on the instruction it
	 * follows) and how often it was executed. NULL until enabled. */
	uint64_t *prof_cycles;
	uint64_t *prof_visits;
	uint32_t prof_words;
	/* The gate: counting starts when the core reaches byte address prof_on
	 * and stops when it reaches prof_off (both UINT32_MAX: always on). */
	uint32_t prof_on, prof_off;
	int prof_active;
} avrsim_t;

/* ---- logging: keep simavr errors on stderr, drop the chatter ---- */
static void quiet_logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
	(void)avr;
	if (level <= LOG_ERROR) {
		fputs("simavr: ", stderr);
		vfprintf(stderr, fmt, ap);
	}
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
	(void)avr;
	(void)how_long;
}

static void on_deinit(avr_t *avr, void *param)
{
	/* avr_terminate (called by simavr when the firmware sleeps with
	 * interrupts off) frees the data space: keep a copy for read_data. */
	avrsim_t *s = (avrsim_t *)param;
	if (avr->data && !s->data_copy) {
		s->data_copy = malloc(s->data_len);
		if (s->data_copy)
			memcpy(s->data_copy, avr->data, s->data_len);
	}
	s->terminated = 1;
}

static void push_change(avrsim_t *s, uint64_t cycle, char port, uint8_t bit, int high)
{
	if (s->nchanges == s->capchanges) {
		size_t cap = s->capchanges ? s->capchanges * 2 : 1024;
		avrsim_change_t *n = realloc(s->changes, cap * sizeof(*n));
		if (!n)
			return;
		s->changes = n;
		s->capchanges = cap;
	}
	avrsim_change_t *c = &s->changes[s->nchanges++];
	memset(c, 0, sizeof(*c));
	c->cycle = cycle;
	c->port = (uint8_t)port;
	c->bit = bit;
	c->high = (uint8_t)(high != 0);
}

static avr_ioport_t *find_port(avrsim_t *s, char name)
{
	for (int i = 0; i < s->nports; i++)
		if (s->ports[i].name == name)
			return s->ports[i].io;
	return NULL;
}

/* Is the timer compare output currently driving its pin (COM bits != 0)? */
static int tcomp_connected(avrsim_t *s, const tcomp_t *tc)
{
	return avr_regbit_get(s->avr, tc->t->comp[tc->comp].com) != 0;
}

/* The level on a pin as the outside world sees it. */
static int pin_level(avrsim_t *s, const watch_t *w)
{
	avr_t *avr = s->avr;
	uint8_t m = (uint8_t)(1u << w->bit);
	if (avr->data[w->io->r_ddr] & m) {
		if (w->tcomp >= 0 && tcomp_connected(s, &s->tcomps[w->tcomp]))
			return s->tcomps[w->tcomp].level;
		return (avr->data[w->io->r_port] & m) != 0;
	}
	return (avr->data[w->io->r_pin] & m) != 0;
}

static void poll_watches(avrsim_t *s)
{
	for (int i = 0; i < s->nwatch; i++) {
		watch_t *w = &s->watch[i];
		int l = pin_level(s, w);
		if (l != w->level) {
			w->level = l;
			push_change(s, s->avr->cycle, w->name, w->bit, l);
		}
	}
}

/* Timer compare output changed (TOV set/clear, compare match). simavr raises
 * this IRQ from its cycle timer, after the instruction in which the event
 * fell due; recover the nominal cycle from the timer's state. */
static void on_tcomp(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	tcomp_t *tc = (tcomp_t *)param;
	avrsim_t *s = NULL;
	/* tc points into s->tcomps: recover s */
	/* (param is the tcomp; the owning avrsim is stored in custom.data) */
	s = (avrsim_t *)tc->t->io.avr->custom.data;
	int level = (value & 0xff) != 0;
	tc->level = level;

	avr_t *avr = s->avr;
	uint64_t now = avr->cycle;
	uint64_t nominal = level ? tc->t->tov_base
	                         : tc->t->tov_base + tc->t->comp[tc->comp].comp_cycles;
	/* outside a small window the guess is wrong (e.g. a raise caused by an
	 * OCR write mid-period): then the change happens now. */
	uint64_t when = (nominal <= now && now - nominal <= 16) ? nominal : now;

	for (int i = 0; i < s->nwatch; i++) {
		watch_t *w = &s->watch[i];
		if (w->tcomp < 0 || &s->tcomps[w->tcomp] != tc)
			continue;
		int l = pin_level(s, w);
		if (l != w->level) {
			w->level = l;
			push_change(s, when, w->name, w->bit, l);
		}
	}
}

static void on_uart(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	avrsim_t *s = (avrsim_t *)param;
	if (s->nuart == s->capuart) {
		size_t cap = s->capuart ? s->capuart * 2 : 1024;
		uint8_t *n = realloc(s->uart, cap);
		if (!n)
			return;
		s->uart = n;
		s->capuart = cap;
	}
	s->uart[s->nuart++] = (uint8_t)value;
}

static avr_cycle_count_t on_wake(avr_t *avr, avr_cycle_count_t when, void *param)
{
	(void)avr;
	(void)when;
	((avrsim_t *)param)->wake_at = 0;
	return 0;
}

/* ---- public API ---- */

/* err: buffer for a message, errlen its size. Returns NULL on failure. */
avrsim_t *avrsim_new(const char *elf_path, const char *mcu, uint32_t freq, char *err, size_t errlen)
{
	static int logger_set = 0;
	if (!logger_set) {
		/* global in simavr; the same function for every thread */
		avr_global_logger_set(quiet_logger);
		logger_set = 1;
	}

	avr_kind_t *kind = NULL;
	for (int i = 0; avr_kind[i] && !kind; i++)
		for (int j = 0; j < 4 && avr_kind[i]->names[j]; j++)
			if (!strcmp(avr_kind[i]->names[j], mcu)) {
				kind = avr_kind[i];
				break;
			}
	if (!kind) {
		snprintf(err, errlen, "unknown mcu '%s' (simavr does not know it)", mcu);
		return NULL;
	}

	/* elf_firmware_t's layout depends on ELF_SYMBOLS: leave slack */
	elf_firmware_t *fw = calloc(1, sizeof(elf_firmware_t) + 4096);
	if (!fw) {
		snprintf(err, errlen, "out of memory");
		return NULL;
	}
	if (elf_read_firmware(elf_path, fw) != 0) {
		snprintf(err, errlen, "simavr could not read the ELF firmware");
		free(fw);
		return NULL;
	}
	if (!fw->flash || fw->flashsize == 0) {
		snprintf(err, errlen, "the ELF file has no .text for the AVR (no code to load)");
		free(fw->flash);
		free(fw);
		return NULL;
	}

	avr_t *avr = kind->make();
	if (!avr) {
		snprintf(err, errlen, "simavr could not make mcu '%s'", mcu);
		free(fw->flash);
		free(fw);
		return NULL;
	}
	if (fw->flashsize > avr->flashend + 1) {
		snprintf(err, errlen, "firmware (%u bytes) does not fit the %s flash (%u bytes)",
		         fw->flashsize, mcu, avr->flashend + 1);
		free(avr);
		free(fw->flash);
		free(fw);
		return NULL;
	}

	avrsim_t *s = calloc(1, sizeof(*s));
	if (!s) {
		snprintf(err, errlen, "out of memory");
		free(avr);
		free(fw->flash);
		free(fw);
		return NULL;
	}
	s->avr = avr;
	s->data_len = avr->ramend + 1;
	avr->custom.deinit = on_deinit;
	avr->custom.data = s;

	avr_init(avr);
	avr->log = LOG_ERROR;
	avr_load_firmware(avr, fw);
	avr->frequency = freq;
	/* Paint the RAM between the static data and the top with a pattern, as
	 * a firmware's own stack painter would in .init1: avr-libc's start-up
	 * only writes .data and .bss, so whatever the stack later overwrites is
	 * its high-water mark (avrsim_stack_low). */
	{
		uint32_t end = (uint32_t)avr->ioend + 1 + fw->datasize + fw->bsssize;
		s->static_end = end > avr->ramend ? avr->ramend : (uint16_t)end;
		for (uint32_t a = s->static_end; a <= avr->ramend; a++)
			avr->data[a] = AVRSIM_STACK_PAINT;
	}
	avr->sleep = no_sleep;

	free(fw->flash);
	free(fw->eeprom);
	free(fw->fuse);
	free(fw->lockbits);
	free(fw);

	/* UART0: no console printing, no real-time poll sleeping; capture bytes */
	uint32_t f = 0;
	if (avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &f) == 0) {
		f &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
		avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &f);
	}
	avr_irq_t *tx = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT);
	if (tx)
		avr_irq_register_notify(tx, on_uart, s);

	/* discover ports, timers with compare outputs, external interrupts */
	for (avr_io_t *io = avr->io_port; io; io = io->next) {
		if (!io->kind)
			continue;
		if (!strcmp(io->kind, "port") && s->nports < MAX_PORTS) {
			s->ports[s->nports].io = (avr_ioport_t *)io;
			s->ports[s->nports].name = ((avr_ioport_t *)io)->name;
			s->nports++;
		}
	}
	for (avr_io_t *io = avr->io_port; io; io = io->next) {
		if (!io->kind)
			continue;
		if (!strcmp(io->kind, "timer")) {
			avr_timer_t *t = (avr_timer_t *)io;
			/* simavr 1.6 bug #579 (fixed upstream in 2026): the 16-bit
			 * timers' WGM mode 14 (fast PWM, TOP = ICR) is tabled as
			 * phase-correct PWM (ICPWM). The waveform looks the same,
			 * but in that kind an OCR write never re-arms the compare:
			 * duty changes are ignored until TCCR/ICR is rewritten.
			 * Table it as fast PWM with TOP = ICR. */
			if (t->r_tcnth && t->wgm_op[14].kind == avr_timer_wgm_pwm &&
			    t->wgm_op[14].top == avr_timer_wgm_reg_icr) {
				t->wgm_op[14].kind = avr_timer_wgm_fast_pwm;
				s->patched_mode14++;
			}
			for (int c = 0; c < AVR_TIMER_COMP_COUNT; c++) {
				avr_regbit_t pin = t->comp[c].com_pin;
				if (!t->comp[c].r_ocr || !pin.reg || s->ntcomps >= MAX_TCOMP)
					continue;
				avr_ioport_t *p = NULL;
				for (int i = 0; i < s->nports; i++)
					if (s->ports[i].io->r_port == pin.reg)
						p = s->ports[i].io;
				if (!p)
					continue;
				tcomp_t *tc = &s->tcomps[s->ntcomps++];
				tc->t = t;
				tc->comp = c;
				tc->io = p;
				tc->bit = pin.bit;
				tc->level = 0;
				avr_irq_register_notify(&t->io.irq[TIMER_IRQ_OUT_COMP + c], on_tcomp, tc);
			}
		} else if (!strcmp(io->kind, "extint")) {
			avr_extint_t *e = (avr_extint_t *)io;
			for (int i = 0; i < EXTINT_COUNT && s->neints < MAX_EINT; i++) {
				if (!e->eint[i].port_ioctl || !e->eint[i].vector.vector)
					continue;
				avr_ioport_t *p = find_port(s, (char)(e->eint[i].port_ioctl & 0xff));
				if (!p)
					continue;
				eint_t *ei = &s->eints[s->neints++];
				ei->ext = e;
				ei->idx = i;
				ei->io = p;
				ei->st.vector = e->eint[i].vector.vector;
				ei->st.port = (uint8_t)p->name;
				ei->st.bit = e->eint[i].port_pin;
				ei->st.byte_addr = (uint32_t)e->eint[i].vector.vector * avr->vector_size;
			}
		}
	}
	return s;
}

void avrsim_free(avrsim_t *s)
{
	if (!s)
		return;
	free(s->prof_cycles);
	free(s->prof_visits);
	if (s->avr) {
		if (!s->terminated)
			avr_terminate(s->avr);
		free(s->avr);
	}
	free(s->data_copy);
	free(s->changes);
	free(s->uart);
	free(s);
}

uint64_t avrsim_cycle(const avrsim_t *s) { return s->avr->cycle; }
uint32_t avrsim_freq(const avrsim_t *s) { return s->avr->frequency; }
uint32_t avrsim_pc(const avrsim_t *s) { return s->avr->pc; }

static int state_of(avrsim_t *s)
{
	int st = s->avr->state;
	if (st == cpu_Done)
		return AVRSIM_DONE;
	if (st == cpu_Crashed || st == cpu_Stopped)
		return AVRSIM_CRASHED;
	return AVRSIM_RUNNING;
}

int avrsim_state(avrsim_t *s) { return state_of(s); }

/* 1 if the port/bit exists */
int avrsim_has_pin(avrsim_t *s, uint8_t port, uint8_t bit)
{
	return bit < 8 && find_port(s, (char)port) != NULL;
}

static void apply_input(avrsim_t *s, uint64_t edge_cycle, char port, uint8_t bit, int high)
{
	if (s->terminated)
		return;
	avr_t *avr = s->avr;
	avr_ioport_t *p = find_port(s, port);
	if (!p || bit > 7)
		return;
	uint8_t m = (uint8_t)(1u << bit);
	int old = (avr->data[p->r_pin] & m) != 0;

	/* make the level stick: simavr re-raises input pins from this
	 * "external" value (instead of the pull-up) on every PORT/DDR write */
	p->external.pull_mask |= m;
	if (high)
		p->external.pull_value |= m;
	else
		p->external.pull_value &= (uint8_t)~m;

	/* interrupt latency bookkeeping, before simavr sees the edge */
	if (old != high) {
		for (int i = 0; i < s->neints; i++) {
			eint_t *ei = &s->eints[i];
			if (ei->io != p || ei->st.bit != bit)
				continue;
			avr_extint_t *e = ei->ext;
			if (!avr_regbit_get(avr, e->eint[ei->idx].vector.enable))
				continue;
			int nisc = e->eint[ei->idx].isc[1].reg ? 2 : 1;
			int mode = avr_regbit_get_array(avr, e->eint[ei->idx].isc, nisc);
			if (nisc == 1)
				mode += 2;
			int trig = (mode == 1) || ((mode == 0 || mode == 2) && !high) || (mode == 3 && high);
			if (!trig)
				continue;
			if (ei->pending)
				ei->st.missed++;
			ei->pending = 1;
			ei->pending_cycle = edge_cycle;
		}
	}

	avr_irq_t *irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(p->name), bit);
	if (irq)
		avr_raise_irq(irq, high ? 1 : 0);
}

void avrsim_set_input(avrsim_t *s, uint8_t port, uint8_t bit, uint8_t high)
{
	if (s->terminated)
		return;
	apply_input(s, s->avr->cycle, (char)port, bit, high);
	poll_watches(s);
}

static void check_vectors(avrsim_t *s)
{
	uint32_t pc = s->avr->pc;
	for (int i = 0; i < s->neints; i++) {
		eint_t *ei = &s->eints[i];
		if (ei->pending && pc == ei->st.byte_addr) {
			uint64_t lat = s->avr->cycle - ei->pending_cycle;
			ei->pending = 0;
			ei->st.count++;
			ei->st.sum += lat;
			if (lat > ei->st.max)
				ei->st.max = lat;
		}
	}
}

static void arm_wake(avrsim_t *s, uint64_t at)
{
	avr_t *avr = s->avr;
	/* a sleeping core jumps to the next cycle timer + 1: arm it one early */
	if (at <= avr->cycle + 1)
		return;
	if (s->wake_at == at)
		return;
	if (s->wake_at)
		avr_cycle_timer_cancel(avr, on_wake, s);
	s->wake_at = at;
	avr_cycle_timer_register(avr, at - 1 - avr->cycle, on_wake, s);
}

/* Run until the cycle counter reaches `target`, applying the sorted edges
 * when their cycle is reached. Returns the state; *consumed = edges applied. */
int avrsim_run_until(avrsim_t *s, uint64_t target, const avrsim_edge_t *edges, size_t n, size_t *consumed)
{
	size_t ei = 0;
	if (s->terminated) {
		if (consumed)
			*consumed = 0;
		return state_of(s);
	}
	avr_t *avr = s->avr;
	int st = state_of(s);
	while (st == AVRSIM_RUNNING) {
		while (ei < n && edges[ei].cycle <= avr->cycle) {
			apply_input(s, edges[ei].cycle, (char)edges[ei].port, edges[ei].bit, edges[ei].high);
			ei++;
		}
		if (ei)
			poll_watches(s);
		if (avr->cycle >= target)
			break;
		if (avr->state == cpu_Sleeping) {
			uint64_t next = (ei < n && edges[ei].cycle < target) ? edges[ei].cycle : target;
			arm_wake(s, next);
		}
		if (s->prof_cycles) {
			uint32_t word = avr->pc >> 1;
			uint64_t before = avr->cycle;
			if (avr->pc == s->prof_on)
				s->prof_active = 1;
			else if (avr->pc == s->prof_off)
				s->prof_active = 0;
			avr_run(avr);
			if (s->prof_active && word < s->prof_words) {
				s->prof_cycles[word] += avr->cycle - before;
				s->prof_visits[word] += 1;
			}
		} else {
			avr_run(avr);
		}
		if (s->terminated) {
			st = state_of(s);
			break;
		}
		check_vectors(s);
		poll_watches(s);
		st = state_of(s);
	}
	if (s->wake_at && !s->terminated) {
		avr_cycle_timer_cancel(avr, on_wake, s);
		s->wake_at = 0;
	}
	if (consumed)
		*consumed = ei;
	return st;
}

/* Watch a pin; returns 0 on success, -1 for an unknown pin, -2 if full. */
int avrsim_watch(avrsim_t *s, uint8_t port, uint8_t bit)
{
	if (s->terminated)
		return -1;
	avr_ioport_t *p = find_port(s, (char)port);
	if (!p || bit > 7)
		return -1;
	for (int i = 0; i < s->nwatch; i++)
		if (s->watch[i].io == p && s->watch[i].bit == bit)
			return 0;
	if (s->nwatch >= MAX_WATCH)
		return -2;
	watch_t *w = &s->watch[s->nwatch];
	w->io = p;
	w->name = (char)port;
	w->bit = bit;
	w->tcomp = -1;
	for (int i = 0; i < s->ntcomps; i++)
		if (s->tcomps[i].io == p && s->tcomps[i].bit == bit)
			w->tcomp = i;
	w->level = pin_level(s, w);
	s->nwatch++;
	return 0;
}

/* Current level of any pin (output model for outputs, PIN bit for inputs).
 * -1 for an unknown pin. */
int avrsim_level(avrsim_t *s, uint8_t port, uint8_t bit)
{
	avr_ioport_t *p = find_port(s, (char)port);
	if (!p || bit > 7)
		return -1;
	for (int i = 0; i < s->nwatch; i++)
		if (s->watch[i].name == (char)port && s->watch[i].bit == bit)
			return s->watch[i].level;
	if (s->terminated)
		return -1;
	watch_t tmp = { .io = p, .name = (char)port, .bit = bit, .tcomp = -1 };
	for (int i = 0; i < s->ntcomps; i++)
		if (s->tcomps[i].io == p && s->tcomps[i].bit == bit)
			tmp.tcomp = i;
	return pin_level(s, &tmp);
}

size_t avrsim_changes_len(const avrsim_t *s) { return s->nchanges; }
/* copy up to max changes out and remove them; returns the number copied */
size_t avrsim_take_changes(avrsim_t *s, avrsim_change_t *out, size_t max)
{
	size_t k = s->nchanges < max ? s->nchanges : max;
	memcpy(out, s->changes, k * sizeof(*out));
	memmove(s->changes, s->changes + k, (s->nchanges - k) * sizeof(*out));
	s->nchanges -= k;
	return k;
}

size_t avrsim_uart_len(const avrsim_t *s) { return s->nuart; }
size_t avrsim_take_uart(avrsim_t *s, uint8_t *out, size_t max)
{
	size_t k = s->nuart < max ? s->nuart : max;
	memcpy(out, s->uart, k);
	memmove(s->uart, s->uart + k, s->nuart - k);
	s->nuart -= k;
	return k;
}

uint16_t avrsim_static_end(const avrsim_t *s)
{
	return s->static_end;
}

uint32_t avrsim_data_len(const avrsim_t *s)
{
	return s->data_len;
}

/* The lowest address above the static data that no longer holds the paint:
 * the deepest the stack has reached (ramend + 1: never touched). */
uint32_t avrsim_stack_low(avrsim_t *s)
{
	const uint8_t *d = s->terminated ? s->data_copy : s->avr->data;
	if (!d)
		return s->data_len;
	uint32_t a = s->static_end;
	while (a < s->data_len && d[a] == AVRSIM_STACK_PAINT)
		a++;
	return a;
}

int avrsim_read_data(avrsim_t *s, uint16_t addr)
{
	if (addr >= s->data_len)
		return -1;
	if (s->terminated)
		return s->data_copy ? s->data_copy[addr] : -1;
	return s->avr->data[addr];
}

size_t avrsim_eint_count(const avrsim_t *s) { return (size_t)s->neints; }
int avrsim_eint_stats(const avrsim_t *s, size_t i, avrsim_eint_stats_t *out)
{
	if (i >= (size_t)s->neints)
		return -1;
	*out = s->eints[i].st;
	return 0;
}

/* The timer behind the compare output on pin (port, bit): the cycle its
 * present period began (its last overflow) and the period's length in
 * cycles. 0 on success, -1 when no timer compare output drives the pin. */
int avrsim_timer_period(avrsim_t *s, uint8_t port, uint8_t bit, uint64_t *start, uint64_t *cycles)
{
	avr_ioport_t *p = find_port(s, (char)port);
	if (!p || bit > 7 || s->terminated)
		return -1;
	for (int i = 0; i < s->ntcomps; i++) {
		tcomp_t *tc = &s->tcomps[i];
		if (tc->io == p && tc->bit == bit) {
			*start = tc->t->tov_base;
			*cycles = tc->t->tov_cycles;
			return 0;
		}
	}
	return -1;
}

/* Starts (or restarts from zero) the per-instruction profile over the whole
 * flash, counting between the core reaching on_pc and reaching off_pc (byte
 * addresses; on_pc = UINT32_MAX counts everything). Returns the number of words profiled, 0 when out of memory. */
uint32_t avrsim_profile_start(avrsim_t *s, uint32_t on_pc, uint32_t off_pc)
{
	s->prof_on = on_pc;
	s->prof_off = off_pc;
	s->prof_active = on_pc == UINT32_MAX;
	uint32_t words = (s->avr->flashend + 1) / 2;
	free(s->prof_cycles);
	free(s->prof_visits);
	s->prof_cycles = calloc(words, sizeof(uint64_t));
	s->prof_visits = calloc(words, sizeof(uint64_t));
	if (!s->prof_cycles || !s->prof_visits) {
		free(s->prof_cycles);
		free(s->prof_visits);
		s->prof_cycles = s->prof_visits = NULL;
		s->prof_words = 0;
		return 0;
	}
	s->prof_words = words;
	return words;
}

/* Copies up to `max` words of the profile; returns how many it has. */
uint32_t avrsim_profile_read(const avrsim_t *s, uint64_t *cycles, uint64_t *visits, uint32_t max)
{
	uint32_t n = s->prof_words < max ? s->prof_words : max;
	if (n && s->prof_cycles) {
		memcpy(cycles, s->prof_cycles, n * sizeof(uint64_t));
		memcpy(visits, s->prof_visits, n * sizeof(uint64_t));
	}
	return s->prof_words;
}
