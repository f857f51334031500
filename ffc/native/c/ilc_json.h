/*
 * ilc_json.h -- a small JSON reader and writer for the learning-state file (ffcore.learning/1).
 *
 * Reader: RFC 8259 JSON into a tree (objects, arrays, strings, numbers, true, false, null), plus the
 * tokens NaN, Infinity and -Infinity that Python's json module writes for non-finite floats (so a
 * file holding them is reported as holding a non-finite value, not as unreadable). Strings are
 * decoded to UTF-8 (\uXXXX escapes and surrogate pairs included); the text must be valid UTF-8;
 * nesting is limited to JSON_MAX_DEPTH. Duplicate object keys: the last one wins (json.loads).
 * Every error names the byte offset and what was expected ("truncated" at the end of the text).
 * Memory comes from the caller's allocator; json_free releases a tree.
 *
 * Writer: numbers with the fewest significant digits that read back to the same double (round-trip
 * precision, 15 to 17 digits; a float keeps a ".0" as Python writes it, a number read as an integer
 * literal is written as one), strings as Python's json.dumps writes them (ASCII only: other
 * characters as \uXXXX), separators ", " and ": ". Numbers are read and written with '.' as the
 * decimal point whatever the host's C locale.
 */
#ifndef FFC_ILC_JSON_H
#define FFC_ILC_JSON_H

#include <stddef.h>
#include <stdio.h>

#define JSON_MAX_DEPTH 64
#define JSON_NUM_LEN 32 /* buffer for one formatted number */

typedef struct {
    void *(*allocate)(size_t nobj, size_t size); /* zeroed, like calloc */
    void (*release)(void *obj);
} JsonAllocator;

typedef enum { JSON_NULL, JSON_FALSE, JSON_TRUE, JSON_NUMBER, JSON_STRING, JSON_ARRAY, JSON_OBJECT } JsonType;

typedef struct JsonValue JsonValue;
struct JsonValue {
    JsonType type;
    double number;    /* JSON_NUMBER */
    int integral;     /* JSON_NUMBER written without fraction or exponent */
    char *string;     /* JSON_STRING: UTF-8, NUL-terminated (may contain NUL from \u0000: see length) */
    size_t length;    /* JSON_STRING: bytes */
    size_t count;     /* JSON_ARRAY, JSON_OBJECT: items */
    JsonValue *items; /* JSON_ARRAY items, JSON_OBJECT values */
    char **keys;      /* JSON_OBJECT keys (NUL-terminated UTF-8) */
};

/* Parse text[0..len-1] into *out; 0 on success, else -1 with the reason in msg. */
int json_parse(const char *text, size_t len, const JsonAllocator *a, JsonValue *out, char *msg, size_t msg_len);
void json_free(JsonValue *v, const JsonAllocator *a);

/* the value of `key` in an object (the last one if repeated), or NULL */
const JsonValue *json_get(const JsonValue *object, const char *key);
JsonValue *json_get_mutable(JsonValue *object, const char *key);

/* Python's == on the decoded values (numbers by value: 1 == 1.0) */
int json_equal(const JsonValue *a, const JsonValue *b);

/* x with the fewest digits that read back exactly; '.' as decimal point. x must be finite. */
void json_format_number(double x, char buf[JSON_NUM_LEN]);
/* the same, written as a float the way Python writes one (2.0, not 2) */
void json_format_float(double x, char buf[JSON_NUM_LEN]);

/* Python-like repr of a value for messages ('text', 0.0005, None, True, [...]), truncated to len */
void json_repr(const JsonValue *v, char *buf, size_t len);

/* write to f; 0 on success (stdio errors are left in ferror(f)) */
int json_write_string(FILE *f, const char *s, size_t len);
int json_write_value(FILE *f, const JsonValue *v);

/* replace a string or number node's value (the node's old string is released) */
int json_set_string(JsonValue *v, const char *s, const JsonAllocator *a);
void json_set_number(JsonValue *v, double x);
void json_set_null(JsonValue *v, const JsonAllocator *a);

#endif /* FFC_ILC_JSON_H */
