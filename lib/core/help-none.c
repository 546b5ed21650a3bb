/*
 * help-none.c - the empty option list of a program whose --help has none.
 *
 * Alone in its file on purpose: a tool links its own list
 * (obj/help/mb-NAME.o, from its man page) before libmb, so this member of
 * the archive is only taken by programs without one (mb-core.h).
 */
#include "core/mb-core.h"

const char *const mb_help_options[] = { NULL };
