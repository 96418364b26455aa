/*
 * paper_example_team.h - the whole team of paper_example for a closed-loop simulator (generated).
 * Not needed in firmware.
 */
#ifndef PAPER_EXAMPLE_TEAM_H
#define PAPER_EXAMPLE_TEAM_H

#include "tfcbf_team.h"

#ifdef __cplusplus
extern "C" {
#endif

extern const tfcbf_team paper_example_team;

#ifdef __cplusplus
}
#endif

#endif /* PAPER_EXAMPLE_TEAM_H */
