/*
 * unicycle_reach_stay_team.h - the whole team of unicycle_reach_stay for a closed-loop simulator (generated).
 * Not needed in firmware.
 */
#ifndef UNICYCLE_REACH_STAY_TEAM_H
#define UNICYCLE_REACH_STAY_TEAM_H

#include "tfcbf_team.h"

#ifdef __cplusplus
extern "C" {
#endif

extern const tfcbf_team unicycle_reach_stay_team;

#ifdef __cplusplus
}
#endif

#endif /* UNICYCLE_REACH_STAY_TEAM_H */
