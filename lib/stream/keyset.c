/* keyset.c - a set of header key names, so that parsing a header of n keys
 * checks duplicates in O(n) rather than comparing every key with every
 * earlier one (a 16,000-key header took 0.7 s that way). */
#include <stdlib.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"

/* FNV-1a over the name's bytes: short upper-case keys that differ in one
 * digit land far apart */
static uint64_t
hash_name(const char *name, size_t n)
{
	uint64_t h = 14695981039346656037u;
	for (size_t i = 0; i < n; i++) {
		h ^= (unsigned char)name[i];
		h *= 1099511628211u;
	}
	return h;
}

void
mbs_keyset_init(struct mbs_keyset *s)
{
	memset(s, 0, sizeof *s);
}

void
mbs_keyset_free(struct mbs_keyset *s)
{
	for (size_t i = 0; i < s->cap; i++)
		free(s->slot[i]);
	free(s->slot);
	mbs_keyset_init(s);
}

/* the slot of name, or of the empty place where it would go */
static size_t
find_slot(struct mbs_keyset *s, const char *name, size_t n)
{
	size_t mask = s->cap - 1, i = (size_t)hash_name(name, n) & mask;
	for (;;) {
		s->probes++;
		const char *k = s->slot[i];
		if (!k || (strlen(k) == n && memcmp(k, name, n) == 0))
			return i;
		i = (i + 1) & mask;
	}
}

static void
grow(struct mbs_keyset *s)
{
	struct mbs_keyset bigger = { 0 };
	bigger.cap = s->cap ? 2 * s->cap : 64;
	bigger.slot = mb_calloc(bigger.cap, sizeof *bigger.slot);
	for (size_t i = 0; i < s->cap; i++)
		if (s->slot[i]) {
			size_t j = find_slot(&bigger, s->slot[i], strlen(s->slot[i]));
			bigger.slot[j] = s->slot[i];
		}
	bigger.n = s->n;
	bigger.probes = s->probes + bigger.probes;
	free(s->slot);
	*s = bigger;
}

int
mbs_keyset_add(struct mbs_keyset *s, const char *name, size_t n)
{
	/* at most half full: a probe sequence stays short */
	if (2 * (s->n + 1) > s->cap)
		grow(s);
	size_t i = find_slot(s, name, n);
	if (s->slot[i])
		return 1;
	char *copy = mb_malloc(n + 1);
	memcpy(copy, name, n);
	copy[n] = 0;
	s->slot[i] = copy;
	s->n++;
	return 0;
}
