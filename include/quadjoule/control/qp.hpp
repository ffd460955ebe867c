#pragma once
// Placeholder: the dense QP solver is being written (issue 4).
