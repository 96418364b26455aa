/*
 * mixed_follow_team.h - the whole team of mixed_follow for a closed-loop simulator (generated).
 * Not needed in firmware.
 */
#ifndef MIXED_FOLLOW_TEAM_H
#define MIXED_FOLLOW_TEAM_H

#include "tfcbf_team.h"

#ifdef __cplusplus
extern "C" {
#endif

extern const tfcbf_team mixed_follow_team;

#ifdef __cplusplus
}
#endif

#endif /* MIXED_FOLLOW_TEAM_H */
