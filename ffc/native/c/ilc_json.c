/*
 * ilc_json.c -- a small JSON reader and writer; see ilc_json.h.
 */
#include "ilc_json.h"

#include <locale.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ locale-independent numbers */
static char decimal_point(void)
{
    const struct lconv *lc = localeconv();
    return (lc != NULL && lc->decimal_point != NULL && lc->decimal_point[0] != '\0') ? lc->decimal_point[0] : '.';
}

void json_format_number(double x, char buf[JSON_NUM_LEN])
{
    char dp = decimal_point(), *p;
    int prec;
    for (prec = 15; prec <= 17; prec++) {
        snprintf(buf, JSON_NUM_LEN, "%.*g", prec, x);
        if (strtod(buf, NULL) == x) {
            break;
        }
    }
    if (dp != '.') {
        for (p = buf; *p; p++) {
            if (*p == dp) {
                *p = '.';
            }
        }
    }
}

void json_format_float(double x, char buf[JSON_NUM_LEN])
{
    json_format_number(x, buf);
    if (strpbrk(buf, ".e") == NULL && strlen(buf) + 2 < JSON_NUM_LEN) {
        strcat(buf, ".0");
    }
}

/* ------------------------------------------------------------------ parser */
typedef struct {
    const unsigned char *s;
    size_t n, pos;
    const JsonAllocator *a;
    char *msg;
    size_t msg_len;
} Parser;

static int fail(Parser *p, const char *expected)
{
    if (p->pos >= p->n) {
        snprintf(p->msg, p->msg_len, "truncated: the text ends at byte %lu where %s was expected",
                 (unsigned long)p->n, expected);
    } else if (p->s[p->pos] >= 0x20 && p->s[p->pos] < 0x7f) {
        snprintf(p->msg, p->msg_len, "invalid JSON at byte %lu: expected %s, found '%c'", (unsigned long)p->pos,
                 expected, p->s[p->pos]);
    } else {
        snprintf(p->msg, p->msg_len, "invalid JSON at byte %lu: expected %s, found byte 0x%02x",
                 (unsigned long)p->pos, expected, p->s[p->pos]);
    }
    return -1;
}

static int out_of_memory(Parser *p)
{
    snprintf(p->msg, p->msg_len, "out of memory at byte %lu", (unsigned long)p->pos);
    return -1;
}

static void skip_space(Parser *p)
{
    while (p->pos < p->n && (p->s[p->pos] == ' ' || p->s[p->pos] == '\t' || p->s[p->pos] == '\n' ||
                             p->s[p->pos] == '\r')) {
        p->pos++;
    }
}

static int literal(Parser *p, const char *word)
{
    size_t len = strlen(word);
    if (p->n - p->pos < len || memcmp(p->s + p->pos, word, len) != 0) {
        return -1;
    }
    p->pos += len;
    return 0;
}

/* grow a buffer of `size`-byte elements to hold at least `need`; 0 on success */
static int grow(Parser *p, void **buf, size_t *cap, size_t need, size_t size)
{
    void *bigger;
    size_t cap2 = *cap ? *cap : 8;
    if (need <= *cap) {
        return 0;
    }
    while (cap2 < need) {
        cap2 *= 2;
    }
    bigger = p->a->allocate(cap2, size);
    if (bigger == NULL) {
        return -1;
    }
    if (*buf != NULL) {
        memcpy(bigger, *buf, *cap * size);
        p->a->release(*buf);
    }
    *buf = bigger;
    *cap = cap2;
    return 0;
}

static int utf8_valid(const unsigned char *s, size_t n, size_t *bad)
{
    size_t i = 0;
    while (i < n) {
        unsigned char c = s[i];
        size_t len, k;
        unsigned long cp;
        if (c < 0x80) {
            i++;
            continue;
        }
        if ((c & 0xe0) == 0xc0) {
            len = 2, cp = c & 0x1f;
        } else if ((c & 0xf0) == 0xe0) {
            len = 3, cp = c & 0x0f;
        } else if ((c & 0xf8) == 0xf0) {
            len = 4, cp = c & 0x07;
        } else {
            *bad = i;
            return 0;
        }
        if (i + len > n) {
            *bad = i;
            return 0;
        }
        for (k = 1; k < len; k++) {
            if ((s[i + k] & 0xc0) != 0x80) {
                *bad = i;
                return 0;
            }
            cp = (cp << 6) | (s[i + k] & 0x3f);
        }
        if ((len == 2 && cp < 0x80) || (len == 3 && cp < 0x800) || (len == 4 && (cp < 0x10000 || cp > 0x10ffff)) ||
            (cp >= 0xd800 && cp <= 0xdfff)) {
            *bad = i;
            return 0;
        }
        i += len;
    }
    return 1;
}

static size_t put_utf8(unsigned long cp, char out[4])
{
    if (cp < 0x80) {
        out[0] = (char)cp;
        return 1;
    }
    if (cp < 0x800) {
        out[0] = (char)(0xc0 | (cp >> 6));
        out[1] = (char)(0x80 | (cp & 0x3f));
        return 2;
    }
    if (cp < 0x10000) {
        out[0] = (char)(0xe0 | (cp >> 12));
        out[1] = (char)(0x80 | ((cp >> 6) & 0x3f));
        out[2] = (char)(0x80 | (cp & 0x3f));
        return 3;
    }
    out[0] = (char)(0xf0 | (cp >> 18));
    out[1] = (char)(0x80 | ((cp >> 12) & 0x3f));
    out[2] = (char)(0x80 | ((cp >> 6) & 0x3f));
    out[3] = (char)(0x80 | (cp & 0x3f));
    return 4;
}

static int hex4(Parser *p, unsigned long *cp)
{
    size_t k;
    *cp = 0;
    for (k = 0; k < 4; k++) {
        unsigned char c;
        if (p->pos >= p->n) {
            return fail(p, "4 hexadecimal digits after \\u");
        }
        c = p->s[p->pos];
        if (c >= '0' && c <= '9') {
            *cp = (*cp << 4) | (unsigned long)(c - '0');
        } else if (c >= 'a' && c <= 'f') {
            *cp = (*cp << 4) | (unsigned long)(c - 'a' + 10);
        } else if (c >= 'A' && c <= 'F') {
            *cp = (*cp << 4) | (unsigned long)(c - 'A' + 10);
        } else {
            return fail(p, "4 hexadecimal digits after \\u");
        }
        p->pos++;
    }
    return 0;
}

/* a string starting at the opening quote; the result is NUL-terminated */
static int parse_string(Parser *p, char **out, size_t *out_len)
{
    char *buf = NULL;
    size_t len = 0, cap = 0;
    p->pos++; /* the opening quote */
    for (;;) {
        unsigned char c;
        char enc[4];
        size_t k, m = 1;
        if (p->pos >= p->n) {
            if (buf) p->a->release(buf);
            return fail(p, "the closing '\"' of a string");
        }
        c = p->s[p->pos];
        if (c == '"') {
            p->pos++;
            break;
        }
        if (c < 0x20) {
            if (buf) p->a->release(buf);
            return fail(p, "a string character (control characters must be escaped)");
        }
        if (c == '\\') {
            unsigned long cp;
            p->pos++;
            if (p->pos >= p->n) {
                if (buf) p->a->release(buf);
                return fail(p, "an escape after '\\'");
            }
            c = p->s[p->pos++];
            switch (c) {
            case '"': enc[0] = '"'; break;
            case '\\': enc[0] = '\\'; break;
            case '/': enc[0] = '/'; break;
            case 'b': enc[0] = '\b'; break;
            case 'f': enc[0] = '\f'; break;
            case 'n': enc[0] = '\n'; break;
            case 'r': enc[0] = '\r'; break;
            case 't': enc[0] = '\t'; break;
            case 'u':
                if (hex4(p, &cp) != 0) {
                    if (buf) p->a->release(buf);
                    return -1;
                }
                if (cp >= 0xd800 && cp <= 0xdbff && p->n - p->pos >= 6 && p->s[p->pos] == '\\' &&
                    p->s[p->pos + 1] == 'u') {
                    unsigned long lo;
                    size_t save = p->pos;
                    p->pos += 2;
                    if (hex4(p, &lo) != 0) {
                        if (buf) p->a->release(buf);
                        return -1;
                    }
                    if (lo >= 0xdc00 && lo <= 0xdfff) {
                        cp = 0x10000 + ((cp - 0xd800) << 10) + (lo - 0xdc00);
                    } else {
                        p->pos = save; /* a lone high surrogate, as Python keeps it */
                    }
                }
                m = put_utf8(cp, enc);
                break;
            default:
                p->pos--;
                if (buf) p->a->release(buf);
                return fail(p, "one of \\\" \\\\ \\/ \\b \\f \\n \\r \\t \\u");
            }
        } else {
            enc[0] = (char)c;
            p->pos++;
        }
        if (grow(p, (void **)&buf, &cap, len + m + 1, 1) != 0) {
            if (buf) p->a->release(buf);
            return out_of_memory(p);
        }
        for (k = 0; k < m; k++) {
            buf[len++] = enc[k];
        }
    }
    if (buf == NULL) {
        buf = (char *)p->a->allocate(1, 1);
        if (buf == NULL) {
            return out_of_memory(p);
        }
    }
    buf[len] = '\0';
    *out = buf;
    *out_len = len;
    return 0;
}

static int parse_number(Parser *p, JsonValue *v)
{
    char tmp[512], dp = decimal_point();
    size_t start = p->pos, len, k;
    int frac = 0;
    if (p->pos < p->n && p->s[p->pos] == '-') {
        p->pos++;
        if (literal(p, "Infinity") == 0) {
            v->type = JSON_NUMBER;
            v->number = -HUGE_VAL;
            return 0;
        }
    }
    if (p->pos < p->n && p->s[p->pos] == '0') {
        p->pos++;
    } else if (p->pos < p->n && p->s[p->pos] >= '1' && p->s[p->pos] <= '9') {
        while (p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9') p->pos++;
    } else {
        return fail(p, "a digit");
    }
    if (p->pos < p->n && p->s[p->pos] == '.') {
        frac = 1;
        p->pos++;
        if (!(p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9')) {
            return fail(p, "a digit after the decimal point");
        }
        while (p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9') p->pos++;
    }
    if (p->pos < p->n && (p->s[p->pos] == 'e' || p->s[p->pos] == 'E')) {
        frac = 1;
        p->pos++;
        if (p->pos < p->n && (p->s[p->pos] == '+' || p->s[p->pos] == '-')) p->pos++;
        if (!(p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9')) {
            return fail(p, "a digit in the exponent");
        }
        while (p->pos < p->n && p->s[p->pos] >= '0' && p->s[p->pos] <= '9') p->pos++;
    }
    len = p->pos - start;
    if (len >= sizeof tmp) {
        p->pos = start;
        return fail(p, "a number of at most 511 characters");
    }
    memcpy(tmp, p->s + start, len);
    tmp[len] = '\0';
    for (k = 0; k < len; k++) {
        if (tmp[k] == '.') {
            tmp[k] = dp;
        }
    }
    v->type = JSON_NUMBER;
    v->number = strtod(tmp, NULL);
    v->integral = !frac;
    return 0;
}

static int parse_value(Parser *p, JsonValue *v, int depth);

/* an array ('[' value, ... ']') or an object ('{' key ':' value, ... '}'): one loop, the object's key in front */
static int parse_container(Parser *p, JsonValue *v, int depth, int object)
{
    const char close = object ? '}' : ']';
    size_t cap = 0, key_cap = 0;
    v->type = object ? JSON_OBJECT : JSON_ARRAY;
    p->pos++;
    skip_space(p);
    if (p->pos < p->n && p->s[p->pos] == close) {
        p->pos++;
        return 0;
    }
    for (;;) {
        if (object) {
            skip_space(p);
            if (!(p->pos < p->n && p->s[p->pos] == '"')) {
                return fail(p, "a '\"' starting an object key");
            }
        }
        if (grow(p, (void **)&v->items, &cap, v->count + 1, sizeof(JsonValue)) != 0 ||
            (object && grow(p, (void **)&v->keys, &key_cap, v->count + 1, sizeof(char *)) != 0)) {
            return out_of_memory(p);
        }
        if (object) {
            size_t key_len;
            if (parse_string(p, &v->keys[v->count], &key_len) != 0) {
                return -1;
            }
            skip_space(p);
            if (!(p->pos < p->n && p->s[p->pos] == ':')) {
                v->count++;
                return fail(p, "':' after an object key");
            }
            p->pos++;
        }
        if (parse_value(p, &v->items[v->count], depth + 1) != 0) {
            v->count++; /* so that json_free releases what the failed item holds */
            return -1;
        }
        v->count++;
        skip_space(p);
        if (p->pos < p->n && p->s[p->pos] == ',') {
            p->pos++;
            continue;
        }
        if (p->pos < p->n && p->s[p->pos] == close) {
            p->pos++;
            return 0;
        }
        return fail(p, object ? "',' or '}'" : "',' or ']'");
    }
}

static int parse_value(Parser *p, JsonValue *v, int depth)
{
    memset(v, 0, sizeof *v);
    if (depth > JSON_MAX_DEPTH) {
        snprintf(p->msg, p->msg_len, "JSON nested deeper than %d levels at byte %lu", JSON_MAX_DEPTH,
                 (unsigned long)p->pos);
        return -1;
    }
    skip_space(p);
    if (p->pos >= p->n) {
        return fail(p, "a value");
    }
    switch (p->s[p->pos]) {
    case '{': return parse_container(p, v, depth, 1);
    case '[': return parse_container(p, v, depth, 0);
    case '"':
        v->type = JSON_STRING;
        return parse_string(p, &v->string, &v->length);
    case 't':
        v->type = JSON_TRUE;
        return literal(p, "true") == 0 ? 0 : fail(p, "true");
    case 'f':
        v->type = JSON_FALSE;
        return literal(p, "false") == 0 ? 0 : fail(p, "false");
    case 'n':
        v->type = JSON_NULL;
        return literal(p, "null") == 0 ? 0 : fail(p, "null");
    case 'N':
        v->type = JSON_NUMBER;
        v->number = NAN;
        return literal(p, "NaN") == 0 ? 0 : fail(p, "NaN");
    case 'I':
        v->type = JSON_NUMBER;
        v->number = HUGE_VAL;
        return literal(p, "Infinity") == 0 ? 0 : fail(p, "Infinity");
    default: return parse_number(p, v);
    }
}

int json_parse(const char *text, size_t len, const JsonAllocator *a, JsonValue *out, char *msg, size_t msg_len)
{
    Parser p;
    size_t bad;
    memset(out, 0, sizeof *out);
    if (!utf8_valid((const unsigned char *)text, len, &bad)) {
        snprintf(msg, msg_len, "not UTF-8 text: invalid byte 0x%02x at byte %lu", ((const unsigned char *)text)[bad],
                 (unsigned long)bad);
        return -1;
    }
    p.s = (const unsigned char *)text;
    p.n = len;
    p.pos = 0;
    p.a = a;
    p.msg = msg;
    p.msg_len = msg_len;
    if (parse_value(&p, out, 0) != 0) {
        json_free(out, a);
        return -1;
    }
    skip_space(&p);
    if (p.pos != p.n) {
        json_free(out, a);
        return fail(&p, "the end of the text after the value");
    }
    return 0;
}

void json_free(JsonValue *v, const JsonAllocator *a)
{
    size_t i;
    if (v == NULL) {
        return;
    }
    if (v->string) a->release(v->string);
    for (i = 0; i < v->count; i++) {
        json_free(&v->items[i], a);
        if (v->keys && v->keys[i]) a->release(v->keys[i]);
    }
    if (v->items) a->release(v->items);
    if (v->keys) a->release(v->keys);
    memset(v, 0, sizeof *v);
}

/* ------------------------------------------------------------------ access */
const JsonValue *json_get(const JsonValue *object, const char *key)
{
    size_t i;
    const JsonValue *found = NULL;
    if (object == NULL || object->type != JSON_OBJECT) {
        return NULL;
    }
    for (i = 0; i < object->count; i++) {
        if (strcmp(object->keys[i], key) == 0) {
            found = &object->items[i];
        }
    }
    return found;
}

JsonValue *json_get_mutable(JsonValue *object, const char *key)
{
    return (JsonValue *)json_get(object, key);
}

int json_equal(const JsonValue *a, const JsonValue *b)
{
    size_t i;
    if (a == NULL || b == NULL) {
        return a == b;
    }
    if (a->type != b->type) {
        return 0;
    }
    switch (a->type) {
    case JSON_NUMBER: return a->number == b->number;
    case JSON_STRING: return a->length == b->length && memcmp(a->string, b->string, a->length) == 0;
    case JSON_ARRAY:
        if (a->count != b->count) return 0;
        for (i = 0; i < a->count; i++) {
            if (!json_equal(&a->items[i], &b->items[i])) return 0;
        }
        return 1;
    case JSON_OBJECT:
        if (a->count != b->count) return 0;
        for (i = 0; i < a->count; i++) {
            if (!json_equal(&a->items[i], json_get(b, a->keys[i]))) return 0;
        }
        return 1;
    default: return 1;
    }
}

/* ------------------------------------------------------------------ modification */
int json_set_string(JsonValue *v, const char *s, const JsonAllocator *a)
{
    size_t len = strlen(s);
    char *copy = (char *)a->allocate(len + 1, 1);
    if (copy == NULL) {
        return -1;
    }
    memcpy(copy, s, len + 1);
    json_free(v, a);
    v->type = JSON_STRING;
    v->string = copy;
    v->length = len;
    return 0;
}

void json_set_number(JsonValue *v, double x)
{
    /* a number node holds no memory */
    v->type = JSON_NUMBER;
    v->number = x;
    v->integral = 0;
}

void json_set_null(JsonValue *v, const JsonAllocator *a)
{
    json_free(v, a);
    v->type = JSON_NULL;
}

/* ------------------------------------------------------------------ writing */
int json_write_string(FILE *f, const char *s, size_t len)
{
    const unsigned char *u = (const unsigned char *)s;
    size_t i = 0;
    fputc('"', f);
    while (i < len) {
        unsigned char c = u[i];
        unsigned long cp = c;
        size_t m = 1, k;
        if (c >= 0x80) { /* decode UTF-8 (validated when read; otherwise each byte as U+00XX) */
            size_t need = (c & 0xe0) == 0xc0 ? 2 : (c & 0xf0) == 0xe0 ? 3 : (c & 0xf8) == 0xf0 ? 4 : 1;
            if (need > 1 && i + need <= len) {
                cp = c & (need == 2 ? 0x1f : need == 3 ? 0x0f : 0x07);
                for (k = 1; k < need; k++) cp = (cp << 6) | (u[i + k] & 0x3f);
                m = need;
            }
        }
        i += m;
        switch (cp) {
        case '"': fputs("\\\"", f); break;
        case '\\': fputs("\\\\", f); break;
        case '\n': fputs("\\n", f); break;
        case '\r': fputs("\\r", f); break;
        case '\t': fputs("\\t", f); break;
        case '\b': fputs("\\b", f); break;
        case '\f': fputs("\\f", f); break;
        default:
            if (cp >= 0x20 && cp < 0x7f) {
                fputc((int)cp, f);
            } else if (cp < 0x10000) {
                fprintf(f, "\\u%04lx", cp);
            } else {
                cp -= 0x10000;
                fprintf(f, "\\u%04lx\\u%04lx", 0xd800 + (cp >> 10), 0xdc00 + (cp & 0x3ff));
            }
        }
    }
    fputc('"', f);
    return ferror(f) ? -1 : 0;
}

int json_write_value(FILE *f, const JsonValue *v)
{
    char num[JSON_NUM_LEN];
    size_t i;
    switch (v->type) {
    case JSON_NULL: fputs("null", f); break;
    case JSON_TRUE: fputs("true", f); break;
    case JSON_FALSE: fputs("false", f); break;
    case JSON_NUMBER:
        if (isnan(v->number)) {
            fputs("NaN", f);
        } else if (isinf(v->number)) {
            fputs(v->number > 0 ? "Infinity" : "-Infinity", f);
        } else if (v->integral) {
            json_format_number(v->number, num);
            fputs(num, f);
        } else {
            json_format_float(v->number, num);
            fputs(num, f);
        }
        break;
    case JSON_STRING: json_write_string(f, v->string, v->length); break;
    case JSON_ARRAY:
        fputc('[', f);
        for (i = 0; i < v->count; i++) {
            if (i) fputs(", ", f);
            json_write_value(f, &v->items[i]);
        }
        fputc(']', f);
        break;
    case JSON_OBJECT:
        fputc('{', f);
        for (i = 0; i < v->count; i++) {
            if (i) fputs(", ", f);
            json_write_string(f, v->keys[i], strlen(v->keys[i]));
            fputs(": ", f);
            json_write_value(f, &v->items[i]);
        }
        fputc('}', f);
        break;
    }
    return ferror(f) ? -1 : 0;
}

/* ------------------------------------------------------------------ repr for messages */
typedef struct {
    char *buf;
    size_t len, used;
} Out;

static void put(Out *o, const char *s)
{
    size_t n = strlen(s);
    if (o->used + 1 >= o->len) return;
    if (n > o->len - 1 - o->used) n = o->len - 1 - o->used;
    memcpy(o->buf + o->used, s, n);
    o->used += n;
    o->buf[o->used] = '\0';
}

static void repr(Out *o, const JsonValue *v, int depth)
{
    char num[JSON_NUM_LEN];
    size_t i;
    if (v == NULL || v->type == JSON_NULL) {
        put(o, "None");
        return;
    }
    switch (v->type) {
    case JSON_TRUE: put(o, "True"); break;
    case JSON_FALSE: put(o, "False"); break;
    case JSON_NUMBER:
        if (isnan(v->number)) put(o, "nan");
        else if (isinf(v->number)) put(o, v->number > 0 ? "inf" : "-inf");
        else {
            json_format_number(v->number, num);
            put(o, num);
        }
        break;
    case JSON_STRING:
        put(o, "'");
        put(o, v->string);
        put(o, "'");
        break;
    case JSON_ARRAY:
    case JSON_OBJECT:
        put(o, v->type == JSON_ARRAY ? "[" : "{");
        for (i = 0; i < v->count && depth < 3; i++) {
            if (i) put(o, ", ");
            if (i >= 8) {
                put(o, "...");
                break;
            }
            if (v->type == JSON_OBJECT) {
                put(o, "'");
                put(o, v->keys[i]);
                put(o, "': ");
            }
            repr(o, &v->items[i], depth + 1);
        }
        put(o, v->type == JSON_ARRAY ? "]" : "}");
        break;
    default: break;
    }
}

void json_repr(const JsonValue *v, char *buf, size_t len)
{
    Out o;
    o.buf = buf;
    o.len = len;
    o.used = 0;
    if (len > 0) buf[0] = '\0';
    repr(&o, v, 0);
}
