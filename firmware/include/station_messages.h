/*
 * station_messages.h: the user messages the station sends to its own programs over the OHC
 * (ohc_protocol/calibration_program.py, survey_program.py and placement_program.py encode
 * them; a test checks that both sides agree on every number here).
 *
 * Calibration program, type STATION_CALIBRATION_TYPE, data:
 *   [0..1] uid (little-endian; STATION_EVERY_ROBOT addresses all, for motions only)
 *   [2] command  [3] sequence (a robot acts once per new (command, sequence): the OHC repeats
 *   a message until the next one)  [4..8] arguments:
 *   CAL_MOTORS       turn_left, turn_right, straight_left, straight_right -> EEPROM
 *   CAL_UID          new uid (little-endian) -> EEPROM
 *   CAL_IR_LOW/HIGH  first entry (0..12), then two table entries, high byte first -> EEPROM
 *   CAL_MOTION_CHECK motion (CAL_FORWARD, CAL_LEFT, CAL_RIGHT), duration in ticks (LE u16):
 *                    moves with the robot's calibrated values, then stops
 *   CAL_DRIVE        left, right, duration in ticks (LE u16): moves with these values
 *   CAL_STOP         stops now
 * Survey program, type STATION_SURVEY_CONTROL_TYPE, data: [0..1] uid (or STATION_EVERY_ROBOT),
 *   [2] mode: SURVEY_BROADCAST or SURVEY_LISTEN. Survey robots broadcast type
 *   STATION_SURVEY_TYPE: [0..1] their uid, [2..3] a counter (LE u16).
 * Placement program, type STATION_PLACEMENT_TYPE, data: [0..1] uid (STATION_EVERY_ROBOT
 *   addresses all, for PLACE_STOP only)  [2] sequence (a robot acts once per new sequence)
 *   [3] move: PLACE_STOP, PLACE_FORWARD, PLACE_LEFT, PLACE_RIGHT  [4..5] ticks (LE u16, 1..):
 *   moves with the robot's calibrated values for that many ticks, then stops.
 */
#ifndef KILOSTATION_STATION_MESSAGES_H
#define KILOSTATION_STATION_MESSAGES_H

#define STATION_EVERY_ROBOT 0xFFFF

#define STATION_CALIBRATION_TYPE 0x40
#define CAL_MOTORS 1
#define CAL_UID 2
#define CAL_IR_LOW 3
#define CAL_IR_HIGH 4
#define CAL_MOTION_CHECK 5
#define CAL_DRIVE 6
#define CAL_STOP 7
#define CAL_FORWARD 1
#define CAL_LEFT 2
#define CAL_RIGHT 3
#define CAL_IR_LAST_START 12

#define STATION_SURVEY_TYPE 0x41
#define STATION_SURVEY_CONTROL_TYPE 0x42
#define SURVEY_BROADCAST 0
#define SURVEY_LISTEN 1

#define STATION_PLACEMENT_TYPE 0x43
#define PLACE_STOP 0
#define PLACE_FORWARD 1
#define PLACE_LEFT 2
#define PLACE_RIGHT 3

#endif /* KILOSTATION_STATION_MESSAGES_H */
