/* conv.c - typed access to record fields.  Records are little-endian on every
 * host; elements are decoded one by one, with a copy fast path when the host
 * is little-endian and the types agree. */
#include <math.h>
#include <string.h>

#include "core/mb-core.h"
#include "stream/mbs.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
#define HOST_LE 0
#else
#define HOST_LE 1
#endif

static uint64_t
load_le(const unsigned char *p, size_t n)
{
	uint64_t v = 0;
	for (size_t i = 0; i < n; i++)
		v |= (uint64_t)p[i] << (8 * i);
	return v;
}

static void
store_le(unsigned char *p, uint64_t v, size_t n)
{
	for (size_t i = 0; i < n; i++)
		p[i] = (unsigned char)(v >> (8 * i));
}

static double
element(const struct mbs_field *f, const unsigned char *base, size_t i)
{
	size_t sz = mbs_type_size(f->type);
	uint64_t bits = load_le(base + i * sz, sz);
	switch (f->type) {
	case MBS_U8:
	case MBS_U16:
	case MBS_U32: return (double)bits;
	case MBS_I32: return (double)(int32_t)(uint32_t)bits;
	case MBS_F32: {
		uint32_t b = (uint32_t)bits;
		float x;
		memcpy(&x, &b, 4);
		return x;
	}
	case MBS_F64: {
		double x;
		memcpy(&x, &bits, 8);
		return x;
	}
	default: return 0;
	}
}

static int64_t
element_int(const struct mbs_field *f, const unsigned char *base, size_t i)
{
	/* integers exactly, without the round trip through a double */
	if (f->type == MBS_U8 || f->type == MBS_U16 || f->type == MBS_U32 || f->type == MBS_I32) {
		size_t sz = mbs_type_size(f->type);
		uint64_t bits = load_le(base + i * sz, sz);
		return f->type == MBS_I32 ? (int32_t)(uint32_t)bits : (int64_t)bits;
	}
	double x = element(f, base, i);
	if (isnan(x))
		return 0;
	if (x >= 9.2e18)
		return INT64_MAX;
	if (x <= -9.2e18)
		return INT64_MIN;
	return (int64_t)llround(x);
}

static double
clampd(double x, double lo, double hi)
{
	if (isnan(x))
		return 0;
	return x < lo ? lo : x > hi ? hi : x;
}

static void
set_element(const struct mbs_field *f, unsigned char *base, size_t i, double x)
{
	size_t sz = mbs_type_size(f->type);
	uint64_t bits;
	switch (f->type) {
	case MBS_U8: bits = (uint64_t)llround(clampd(x, 0, 255)); break;
	case MBS_U16: bits = (uint64_t)llround(clampd(x, 0, 65535)); break;
	case MBS_U32: bits = (uint64_t)llround(clampd(x, 0, 4294967295.0)); break;
	case MBS_I32:
		bits = (uint32_t)(int32_t)llround(clampd(x, -2147483648.0, 2147483647.0));
		break;
	case MBS_F32: {
		float y = (float)x;
		uint32_t b;
		memcpy(&b, &y, 4);
		bits = b;
		break;
	}
	case MBS_F64: memcpy(&bits, &x, 8); break;
	default: return;
	}
	store_le(base + i * sz, bits, sz);
}

/* Whole fields as floats or doubles: one copy where the field holds that very
 * type on a little-endian host, else element by element through the
 * conversions above.  Written once for both types (mbs_get_f32, mbs_get_f64,
 * mbs_put_f32, mbs_put_f64). */
#define REAL_FIELD_ACCESS(suffix, T, TYPE)                                          \
	void mbs_get_##suffix(const struct mbs_field *f, const void *rec, T *dst)   \
	{                                                                           \
		const unsigned char *base = (const unsigned char *)rec + f->offset; \
		if (HOST_LE && f->type == TYPE) {                                   \
			memcpy(dst, base, f->size);                                 \
			return;                                                     \
		}                                                                   \
		for (size_t i = 0; i < f->count; i++)                               \
			dst[i] = (T)element(f, base, i);                            \
	}                                                                           \
	void mbs_put_##suffix(const struct mbs_field *f, void *rec, const T *src)   \
	{                                                                           \
		unsigned char *base = (unsigned char *)rec + f->offset;             \
		if (HOST_LE && f->type == TYPE) {                                   \
			memcpy(base, src, f->size);                                 \
			return;                                                     \
		}                                                                   \
		for (size_t i = 0; i < f->count; i++)                               \
			set_element(f, base, i, src[i]);                            \
	}

REAL_FIELD_ACCESS(f32, float, MBS_F32)
REAL_FIELD_ACCESS(f64, double, MBS_F64)

void
mbs_get_i64(const struct mbs_field *f, const void *rec, int64_t *dst)
{
	const unsigned char *base = (const unsigned char *)rec + f->offset;
	for (size_t i = 0; i < f->count; i++)
		dst[i] = element_int(f, base, i);
}

void
mbs_put_i64(const struct mbs_field *f, void *rec, const int64_t *src)
{
	unsigned char *base = (unsigned char *)rec + f->offset;
	size_t sz = mbs_type_size(f->type);
	for (size_t i = 0; i < f->count; i++) {
		int64_t v = src[i];
		switch (f->type) {
		case MBS_U8:
			store_le(base + i, (uint64_t)(v < 0 ? 0 : v > 255 ? 255 : v), 1);
			break;
		case MBS_U16:
			store_le(base + 2 * i, (uint64_t)(v < 0 ? 0 : v > 65535 ? 65535 : v), 2);
			break;
		case MBS_U32:
			store_le(base + 4 * i,
				(uint64_t)(v < 0                   ? 0
						: v > 4294967295LL ? 4294967295LL
								   : v),
				4);
			break;
		case MBS_I32:
			store_le(base + 4 * i,
				(uint32_t)(int32_t)(v < INT32_MIN ? INT32_MIN
						: v > INT32_MAX   ? INT32_MAX
								  : v),
				4);
			break;
		default:
			set_element(f, base, i, (double)v);
			(void)sz;
			break;
		}
	}
}

/* Little-endian binary32 elements with every exponent bit set (infinite or
 * NaN).  A 600-element key is checked on every read, so first a quick test
 * 16 lanes at a time (x * 0 is 0 for a finite x and NaN otherwise), then a
 * count only where it failed. */
typedef float floats4 __attribute__((vector_size(4 * sizeof(float))));

static size_t
count_nonfinite_f32(const unsigned char *v, size_t n)
{
	/* four vectors of four: registers on every x86-64, no spills */
	floats4 a0 = { 0 }, a1 = { 0 }, a2 = { 0 }, a3 = { 0 };
	size_t i = 0, count = 0;
	for (; i + 16 <= n; i += 16) {
		floats4 x0, x1, x2, x3;
		memcpy(&x0, v + 4 * i, sizeof x0);
		memcpy(&x1, v + 4 * i + 16, sizeof x1);
		memcpy(&x2, v + 4 * i + 32, sizeof x2);
		memcpy(&x3, v + 4 * i + 48, sizeof x3);
		a0 += x0 * 0.0f;
		a1 += x1 * 0.0f;
		a2 += x2 * 0.0f;
		a3 += x3 * 0.0f;
	}
	floats4 acc = (a0 + a1) + (a2 + a3);
	int clean = 1;
	for (int l = 0; l < 4; l++)
		clean &= acc[l] == 0;
	for (size_t j = clean ? i : 0; j < n; j++) {
		uint32_t w;
		memcpy(&w, v + 4 * j, sizeof w);
		count += (w & 0x7f800000u) == 0x7f800000u;
	}
	return count;
}

size_t
mbs_nonfinite(const struct mbs_field *f, const void *rec)
{
	if (f->type != MBS_F32 && f->type != MBS_F64)
		return 0;
	const unsigned char *base = (const unsigned char *)rec + f->offset;
	size_t bad = 0;
	if (HOST_LE && f->type == MBS_F32)
		return count_nonfinite_f32(base, f->count);
	for (size_t i = 0; i < f->count; i++)
		bad += !isfinite(element(f, base, i));
	return bad;
}
