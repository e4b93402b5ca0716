/*
 * json.c: a small JSON value tree with reference counts, for Kilombo's json_state callback
 * (the API of include/jansson.h).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "jansson.h"

typedef enum { J_OBJECT, J_ARRAY, J_STRING, J_INTEGER, J_REAL, J_TRUE, J_FALSE, J_NULL } kind_t;

struct json_t {
    kind_t kind;
    size_t refs;
    json_int_t integer;
    double real;
    char *string;
    char **keys;        /* objects: keys[k] -> items[k] */
    json_t **items;     /* objects and arrays */
    size_t size, cap;
};

static json_t *make(kind_t kind)
{
    json_t *json = calloc(1, sizeof *json);
    if (json) {
        json->kind = kind;
        json->refs = 1;
    }
    return json;
}

json_t *json_object(void) { return make(J_OBJECT); }
json_t *json_array(void) { return make(J_ARRAY); }
json_t *json_true(void) { return make(J_TRUE); }
json_t *json_false(void) { return make(J_FALSE); }
json_t *json_null(void) { return make(J_NULL); }

json_t *json_string(const char *value)
{
    json_t *json = value ? make(J_STRING) : NULL;
    if (json && !(json->string = strdup(value))) {
        free(json);
        return NULL;
    }
    return json;
}

json_t *json_integer(json_int_t value)
{
    json_t *json = make(J_INTEGER);
    if (json)
        json->integer = value;
    return json;
}

json_t *json_real(double value)
{
    json_t *json = make(J_REAL);
    if (json)
        json->real = value;
    return json;
}

json_t *json_incref(json_t *json)
{
    if (json)
        json->refs++;
    return json;
}

void json_decref(json_t *json)
{
    if (!json || --json->refs)
        return;
    for (size_t k = 0; k < json->size; k++) {
        if (json->keys)
            free(json->keys[k]);
        json_decref(json->items[k]);
    }
    free(json->keys);
    free(json->items);
    free(json->string);
    free(json);
}

static int grow(json_t *json)
{
    if (json->size < json->cap)
        return 0;
    size_t cap = json->cap ? 2 * json->cap : 8;
    json_t **items = realloc(json->items, cap * sizeof *items);
    if (!items)
        return -1;
    json->items = items;
    if (json->kind == J_OBJECT) {
        char **keys = realloc(json->keys, cap * sizeof *keys);
        if (!keys)
            return -1;
        json->keys = keys;
    }
    json->cap = cap;
    return 0;
}

int json_object_set_new(json_t *object, const char *key, json_t *value)
{
    if (!object || object->kind != J_OBJECT || !key || !value) {
        json_decref(value);
        return -1;
    }
    for (size_t k = 0; k < object->size; k++) {
        if (!strcmp(object->keys[k], key)) {
            json_decref(object->items[k]);
            object->items[k] = value;
            return 0;
        }
    }
    char *copy = strdup(key);
    if (!copy || grow(object)) {
        free(copy);
        json_decref(value);
        return -1;
    }
    object->keys[object->size] = copy;
    object->items[object->size++] = value;
    return 0;
}

int json_object_set(json_t *object, const char *key, json_t *value)
{
    return json_object_set_new(object, key, json_incref(value));
}

json_t *json_object_get(const json_t *object, const char *key)
{
    if (!object || object->kind != J_OBJECT || !key)
        return NULL;
    for (size_t k = 0; k < object->size; k++)
        if (!strcmp(object->keys[k], key))
            return object->items[k];
    return NULL;
}

size_t json_object_size(const json_t *object)
{
    return object && object->kind == J_OBJECT ? object->size : 0;
}

int json_array_append_new(json_t *array, json_t *value)
{
    if (!array || array->kind != J_ARRAY || !value || grow(array)) {
        json_decref(value);
        return -1;
    }
    array->items[array->size++] = value;
    return 0;
}

int json_array_append(json_t *array, json_t *value)
{
    return json_array_append_new(array, json_incref(value));
}

json_t *json_array_get(const json_t *array, size_t index)
{
    return array && array->kind == J_ARRAY && index < array->size ? array->items[index] : NULL;
}

size_t json_array_size(const json_t *array)
{
    return array && array->kind == J_ARRAY ? array->size : 0;
}

json_int_t json_integer_value(const json_t *json)
{
    return json && json->kind == J_INTEGER ? json->integer : 0;
}

double json_real_value(const json_t *json)
{
    return json && json->kind == J_REAL ? json->real : 0.0;
}

const char *json_string_value(const json_t *json)
{
    return json && json->kind == J_STRING ? json->string : NULL;
}

typedef struct {
    char *text;
    size_t used, cap;
} out_t;

static void put(out_t *out, const char *bytes, size_t n)
{
    if (out->used + n + 1 > out->cap) {
        size_t cap = out->cap ? out->cap : 256;
        while (cap < out->used + n + 1)
            cap *= 2;
        char *grown = realloc(out->text, cap);
        if (!grown)
            return;
        out->text = grown;
        out->cap = cap;
    }
    memcpy(out->text + out->used, bytes, n);
    out->used += n;
    out->text[out->used] = 0;
}

static void put_string(out_t *out, const char *s)
{
    put(out, "\"", 1);
    for (; *s; s++) {
        char escaped[8];
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') {
            escaped[0] = '\\';
            escaped[1] = (char)c;
            put(out, escaped, 2);
        } else if (c < 0x20) {
            int n = snprintf(escaped, sizeof escaped, "\\u%04x", c);
            put(out, escaped, (size_t)n);
        } else {
            put(out, (const char *)&c, 1);
        }
    }
    put(out, "\"", 1);
}

static void dump(out_t *out, const json_t *json)
{
    char number[64];
    int n;
    if (!json) {
        put(out, "null", 4);
        return;
    }
    switch (json->kind) {
    case J_OBJECT:
    case J_ARRAY:
        put(out, json->kind == J_OBJECT ? "{" : "[", 1);
        for (size_t k = 0; k < json->size; k++) {
            if (k)
                put(out, ", ", 2);
            if (json->kind == J_OBJECT) {
                put_string(out, json->keys[k]);
                put(out, ": ", 2);
            }
            dump(out, json->items[k]);
        }
        put(out, json->kind == J_OBJECT ? "}" : "]", 1);
        break;
    case J_STRING:
        put_string(out, json->string);
        break;
    case J_INTEGER:
        n = snprintf(number, sizeof number, "%lld", json->integer);
        put(out, number, (size_t)n);
        break;
    case J_REAL:
        n = snprintf(number, sizeof number, "%.17g", json->real);
        put(out, number, (size_t)n);
        break;
    case J_TRUE:
        put(out, "true", 4);
        break;
    case J_FALSE:
        put(out, "false", 5);
        break;
    case J_NULL:
        put(out, "null", 4);
        break;
    }
}

char *json_dumps(const json_t *json, size_t flags)
{
    (void)flags;
    out_t out = {NULL, 0, 0};
    dump(&out, json);
    return out.text;
}
