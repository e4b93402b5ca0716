/*
 * kilombo.h: Kilombo's conventions, so a program written for the Kilombo simulator builds
 * unchanged for the robot and for this project's simulator (sim_backend/native).
 *
 * REGISTER_USERDATA(T) declares `T *mydata`, the robot's own data: on the robot one instance;
 * in simulation (SIMULATOR defined) one per robot, pointed to before the robot's code runs.
 * SET_CALLBACK(id, fn) registers a simulator callback (nothing on the robot):
 *   botinfo     char *fn(void)                   text about the robot
 *   json_state  json_t *fn(void)                 the robot's state as JSON
 *   lighting    int16_t fn(double x, double y)   get_ambientlight() at arena x, y (mm)
 *   obstacles   int fn(double x, double y, double *dx, double *dy)
 *                                                nonzero: (x, y) is inside an obstacle; the
 *                                                robot is moved by (dx, dy)
 *   reset       void fn(void)                    re-initialise the robot on request
 */
#ifndef KILOSTATION_KILOMBO_H
#define KILOSTATION_KILOMBO_H

#include <kilolib.h>

#ifdef SIMULATOR
#include <jansson.h>

#define REGISTER_USERDATA(T) \
    int UserdataSize = sizeof(T); \
    T *mydata;
#define SET_CALLBACK(ID, FN) kilombo_set_##ID(FN)

void kilombo_set_botinfo(char *(*fn)(void));
void kilombo_set_json_state(json_t *(*fn)(void));
void kilombo_set_lighting(int16_t (*fn)(double x, double y));
void kilombo_set_obstacles(int (*fn)(double x, double y, double *dx, double *dy));
void kilombo_set_reset(void (*fn)(void));
#else
#define REGISTER_USERDATA(T) \
    T myuserdata; \
    T *mydata = &myuserdata;
#define SET_CALLBACK(ID, FN)
#endif

#endif /* KILOSTATION_KILOMBO_H */
