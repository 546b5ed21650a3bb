/* err.c - the one error function, warnings, usage (and the operand checks
 * that end in it), program name, history line. */
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "core/mb-core.h"

/* Error exits: remove half-written files, then _exit.  Buffered standard
 * output is deliberately not flushed (a failed tool must not push a partial
 * record down the pipe), and nothing else at-exit runs: a tool that dies
 * has nothing left worth doing. */
static _Noreturn void
fail_exit(int status)
{
	mb_tmpfile_remove_all();
	_exit(status);
}

/* Set once by mb_init at the start of main; read-only afterwards. */
static const char *progname = "mb";
static const char *usage_line = "";
static char *cmdline;

/* --help: the usage, the options of the tool or of its mode ("mb-synth
 * photos" is mode "photos" of mb-synth) one a line, and the man page. */
static void
help(void)
{
	const char *space = strchr(progname, ' ');
	const char *mode = space ? space + 1 : "";
	int page = space ? (int)(space - progname) : (int)strlen(progname);

	printf("usage: %s\n", usage_line);
	for (const char *const *m = mb_help_options; m[0]; m += 2)
		if (strcmp(m[0], mode) == 0)
			fputs(m[1], stdout);
	printf("see %.*s(1)\n", page, progname);
}

void
mb_init(int argc, char **argv, const char *usage)
{
	if (argc > 0 && argv[0]) {
		const char *slash = strrchr(argv[0], '/');
		progname = slash ? slash + 1 : argv[0];
	}
	usage_line = usage ? usage : "";
	/* The command line as history: the tool's name, then each argument
	 * quoted so that the line could be pasted back into a shell. */
	size_t len = strlen(progname) + 1, cap = len + 64;
	cmdline = mb_malloc(cap);
	strcpy(cmdline, progname);
	for (int i = 1; i < argc; i++) {
		char *q = mb_quote(argv[i]);
		size_t ql = strlen(q);
		if (len + ql + 2 > cap) {
			cap = 2 * (len + ql + 2);
			cmdline = mb_realloc(cmdline, cap);
		}
		cmdline[len - 1] = ' ';
		memcpy(cmdline + len, q, ql + 1);
		len += ql + 1;
		free(q);
	}
	if (argc > 1 && (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0)) {
		help();
		mb_close_stdout();
		exit(0);
	}
	if (argc > 1 && strcmp(argv[1], "--version") == 0) {
		printf("%s (mb) %s, vector kernels %s\n", progname, MB_VERSION, mb_isa());
		mb_close_stdout();
		exit(0);
	}
}

const char *
mb_progname(void)
{
	return progname;
}
const char *
mb_cmdline(void)
{
	return cmdline ? cmdline : progname;
}

static void
vmessage(const char *prefix, const char *fmt, va_list ap)
{
	int saved = errno;
	fprintf(stderr, "%s: %s", progname, prefix);
	vfprintf(stderr, fmt, ap);
	size_t n = strlen(fmt);
	if (n > 0 && fmt[n - 1] == ':')
		fprintf(stderr, " %s", strerror(saved));
	fputc('\n', stderr);
}

/* vmessage of the caller's own fmt and arguments: mb_die, mb_warn and
 * mb_usage_error differ only in the prefix and what follows */
#define MESSAGE(prefix)                    \
	do {                               \
		va_list ap;                \
		va_start(ap, fmt);         \
		vmessage(prefix, fmt, ap); \
		va_end(ap);                \
	} while (0)

void
mb_die(const char *fmt, ...)
{
	MESSAGE("");
	fail_exit(1);
}

void
mb_warn(const char *fmt, ...)
{
	MESSAGE("warning: ");
}

void
mb_usage(void)
{
	fprintf(stderr, "usage: %s\n", usage_line);
	fail_exit(2);
}

void
mb_usage_error(const char *fmt, ...)
{
	MESSAGE("");
	mb_usage();
}

char **
mb_operands(int argc, char **argv, int min, int max, const char *why, int *n)
{
	int left = argc - optind;
	if (left < min || (max >= 0 && left > max)) {
		if (!why)
			mb_usage();
		mb_usage_error("%s", why);
	}
	if (n)
		*n = left;
	return argv + optind;
}

void
mb_no_operands(int argc, char **argv)
{
	if (optind != argc)
		mb_usage_error("unexpected argument '%s'", argv[optind]);
}

const char *
mb_operand(int argc, char **argv, const char *dflt, const char *why)
{
	int n;
	char **a = mb_operands(argc, argv, 0, 1, why, &n);
	return n ? a[0] : dflt;
}

void
mb_close_stdout(void)
{
	/* fclose reports what fflush could not: a full disk shows up late. */
	if (fflush(stdout) != 0 || ferror(stdout)) {
		int e = errno;
		fclose(stdout);
		errno = e;
		mb_die("write error on stdout:");
	}
	if (fclose(stdout) != 0)
		mb_die("write error on stdout:");
}

/* Shell quoting for history lines: bare when the word is made of safe
 * characters, single quotes otherwise, $'...' when it holds control
 * characters (a history line must stay one line). */
char *
mb_quote(const char *w)
{
	static const char safe[] =
		"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_./:=,+-@%^";
	size_t n = strlen(w);
	int plain = n > 0, ctrl = 0;
	for (size_t i = 0; i < n; i++) {
		if (!strchr(safe, w[i]))
			plain = 0;
		if ((unsigned char)w[i] < 32 || w[i] == 127)
			ctrl = 1;
	}
	if (plain)
		return mb_strdup(w);
	char *q = mb_mallocarray(n + 1, 4), *p = q;
	p += sprintf(p, ctrl ? "$'" : "'");
	for (size_t i = 0; i < n; i++) {
		unsigned char c = (unsigned char)w[i];
		if (ctrl) {
			if (c < 32 || c == 127 || c == '\\' || c == '\'')
				p += sprintf(p, "\\%03o", c);
			else
				*p++ = (char)c;
		} else if (c == '\'') {
			p += sprintf(p, "'\\''");
		} else {
			*p++ = (char)c;
		}
	}
	*p++ = '\'';
	*p = 0;
	return q;
}
