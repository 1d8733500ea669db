/* What the programs over frame files (core_trace.c, core_ecu.c) share: reading a frame
 * file (frame_file.h) record by record into static buffers, and writing exact lines
 * without printf's %a (newlib-nano's printf has none). Included by one source file each. */
#ifndef FRAME_IO_H
#define FRAME_IO_H

#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "frame_file.h"

#define FRAME_IO_BLOCK 256                  /* records read at a time */

static inline char *put(char *p, const char *s)
{
    while (*s != '\0') {
        *p++ = *s++;
    }
    return p;
}

static inline char *put_decimal(char *p, unsigned long n)
{
    char digits[24];
    int k = 0;
    do {
        digits[k++] = (char)('0' + (int)(n % 10u));
        n /= 10u;
    } while (n != 0u && k < (int)sizeof digits);
    while (k > 0) {
        *p++ = digits[--k];
    }
    return p;
}

/* ' ' and x as C99's %a writes a double (glibc's digits: no trailing zeros, subnormals as
 * 0x0.xp-1022), so the line is exact and float.fromhex reads it */
static inline char *put_hex(char *p, double x)
{
    static const char hex[] = "0123456789abcdef";
    const uint64_t frac_mask = (UINT64_C(1) << 52) - 1u;
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    *p++ = ' ';
    if ((bits >> 63) != 0u) {
        *p++ = '-';
    }
    const uint32_t e = (uint32_t)(bits >> 52) & 0x7FFu;
    uint64_t f = bits & frac_mask;
    if (e == 0x7FFu) {
        return put(p, f != 0u ? "nan" : "inf");
    }
    /* a subnormal is 0x0.f times 2^-1022, zero 0x0p+0 */
    const long exponent = e != 0u ? (long)e - 1023L : (f != 0u ? -1022L : 0L);
    p = put(p, e == 0u ? "0x0" : "0x1");
    if (f != 0u) {
        *p++ = '.';
        for (int k = 0; k < 13 && f != 0u; k++) {
            *p++ = hex[(f >> 48) & 0xFu];
            f = (f << 4) & frac_mask;
        }
    }
    *p++ = 'p';
    *p++ = exponent < 0 ? '-' : '+';
    return put_decimal(p, (unsigned long)(exponent < 0 ? -exponent : exponent));
}

static inline int frame_io_fail(const char *program, const char *path, const char *what)
{
    fflush(stdout);
    fputs(program, stderr);
    fputs(": ", stderr);
    fputs(path, stderr);
    fputs(": ", stderr);
    fputs(what, stderr);
    fputs("\n", stderr);
    return 1;
}

static char frame_io_out[4096];
static char frame_io_in[4096];
static uint8_t frame_io_block[FRAME_IO_BLOCK * FRAME_RECORD_SIZE];

/* on_record(ctx, index, record) for every record of the file at path, in order, with
 * stdout fully buffered; 0, or 1 with one line on stderr ("PROGRAM: PATH: what") when the
 * file cannot be read or is not of the format. */
static inline int for_each_record(const char *program, const char *path,
                           void (*on_record)(void *ctx, long index, const uint8_t *record),
                           void *ctx)
{
    setvbuf(stdout, frame_io_out, _IOFBF, sizeof frame_io_out);
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        return frame_io_fail(program, path, "cannot open");
    }
    setvbuf(f, frame_io_in, _IOFBF, sizeof frame_io_in);
    char magic[FRAME_FILE_MAGIC_SIZE];
    if (fread(magic, 1u, sizeof magic, f) != sizeof magic
        || memcmp(magic, FRAME_FILE_MAGIC, sizeof magic) != 0) {
        fclose(f);
        return frame_io_fail(program, path,
                             "not a frame file (its first bytes are not FRAME_FILE_MAGIC)");
    }
    long index = 0;
    int status = 0;
    while (index < FRAME_FILE_MAX_RECORDS) {
        const size_t n = fread(frame_io_block, 1u, sizeof frame_io_block, f);
        for (size_t r = 0u; r + FRAME_RECORD_SIZE <= n && index < FRAME_FILE_MAX_RECORDS;
             r += FRAME_RECORD_SIZE) {
            on_record(ctx, index++, frame_io_block + r);
        }
        if (n % FRAME_RECORD_SIZE != 0u) {
            status = frame_io_fail(program, path, "ends inside a record");
        }
        if (n < sizeof frame_io_block || status != 0) {
            break;
        }
    }
    if (status == 0 && index >= FRAME_FILE_MAX_RECORDS && fgetc(f) != EOF) {
        status = frame_io_fail(program, path, "more frames than FRAME_FILE_MAX_RECORDS");
    }
    if (status == 0 && ferror(f)) {
        status = frame_io_fail(program, path, "read error");
    }
    fclose(f);
    return status;
}

static inline uint32_t le32(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16)
           | ((uint32_t)b[3] << 24);
}

#endif
