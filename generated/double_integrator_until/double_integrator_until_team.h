/*
 * double_integrator_until_team.h - the whole team of double_integrator_until for a closed-loop simulator (generated).
 * Not needed in firmware.
 */
#ifndef DOUBLE_INTEGRATOR_UNTIL_TEAM_H
#define DOUBLE_INTEGRATOR_UNTIL_TEAM_H

#include "tfcbf_team.h"

#ifdef __cplusplus
extern "C" {
#endif

extern const tfcbf_team double_integrator_until_team;

#ifdef __cplusplus
}
#endif

#endif /* DOUBLE_INTEGRATOR_UNTIL_TEAM_H */
