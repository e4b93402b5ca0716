/*
 * jansson.h on the host: the part of the Jansson JSON API that Kilombo programs use in their
 * json_state callback (build values, put them in objects and arrays, reference counts).
 * The runtime's own implementation (runtime/json.c), not Jansson.
 */
#ifndef KILO_HOST_JANSSON_H
#define KILO_HOST_JANSSON_H

#include <stddef.h>

typedef long long json_int_t;
typedef struct json_t json_t;

json_t *json_object(void);
json_t *json_array(void);
json_t *json_string(const char *value);
json_t *json_integer(json_int_t value);
json_t *json_real(double value);
json_t *json_true(void);
json_t *json_false(void);
json_t *json_null(void);
#define json_boolean(value) ((value) ? json_true() : json_false())

json_t *json_incref(json_t *json);
void json_decref(json_t *json);

int json_object_set(json_t *object, const char *key, json_t *value);
int json_object_set_new(json_t *object, const char *key, json_t *value);
json_t *json_object_get(const json_t *object, const char *key);
size_t json_object_size(const json_t *object);
int json_array_append(json_t *array, json_t *value);
int json_array_append_new(json_t *array, json_t *value);
json_t *json_array_get(const json_t *array, size_t index);
size_t json_array_size(const json_t *array);

json_int_t json_integer_value(const json_t *json);
double json_real_value(const json_t *json);
const char *json_string_value(const json_t *json);

/* Serialise (flags are accepted and ignored); free() the result. */
char *json_dumps(const json_t *json, size_t flags);

#endif /* KILO_HOST_JANSSON_H */
